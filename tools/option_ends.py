"""Where do the options of a results directory's runs end? A privileged diagnostic of issue 24
(docs/exploration.md): it reads the poses the causal map recorded (the simulator's, never seen
by a learner).

For every run's ``causal_map.npz``: the transitions and executions recorded, the executions
that reached the goal, the smallest y and largest x of a transition's mean end position, and
the share of executions whose transition ends below ``Y`` metres (on the U-maze, y < 4.5 m is
anywhere outside the top corridor the robot starts in).

    .venv/bin/python tools/option_ends.py runs/explore-umaze 4.5
"""

from __future__ import annotations

import sys
from pathlib import Path

import sopta


def main() -> None:
    directory, below = Path(sys.argv[1]), float(sys.argv[2])
    for path in sorted(directory.glob("conditions/*/run-*/causal_map.npz")):
        arrays, _ = sopta.load_state(path, kind="causal_map")
        count, position = arrays["count"], arrays["position"]
        seen = count > 0
        ends = position[seen] / count[seen][:, None]
        share = count[seen][ends[:, 1] < below].sum() / max(count.sum(), 1)
        print(
            f"{path.parent.parent.name}/{path.parent.name}: {int(seen.sum())} transitions, "
            f"{int(count.sum())} executions, {int(arrays['goal_count'].sum())} at the goal; "
            f"lowest end y {ends[:, 1].min():.2f}, largest end x {ends[:, 0].max():.2f}; "
            f"{100 * share:.1f}% of executions end below y = {below:g}"
        )


if __name__ == "__main__":
    main()
