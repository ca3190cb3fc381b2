"""The live progress display of ``sopta run``."""

from __future__ import annotations

import sys
import threading
from typing import Any

from .._base.errors import SoptaError
from .store import ResultsStore

__all__ = ["Progress"]


class Progress:
    """A live display fed by the episode logs on disk (works for any runner); without a
    terminal (CI, nohup, a pipe) one line per finished feature set and run instead, so that a
    long run is never silent for minutes."""

    def __init__(
        self,
        store: ResultsStore,
        agents: dict[str, Any],
        runs: int,
        episodes: int,
        *,
        enabled: bool,
    ) -> None:
        self.store = store
        self.conditions = list(agents)
        self.runs = runs
        self.episodes = episodes
        self.enabled = enabled and sys.stderr.isatty()
        #: no terminal, not quiet: a line per finished job
        self.lines = enabled and not self.enabled
        self._finished = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._message = ""

    def phase(self, message: str) -> None:
        self._message = message

    def finished(self, what: str, total: int) -> None:
        """A job finished: in line mode, say so (``[done/total] what``) on stderr."""
        self._finished += 1
        if self.lines:
            print(f"sopta: [{self._finished}/{total}] {what}", file=sys.stderr, flush=True)

    def start(self) -> None:
        if self.enabled:
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _scan(self) -> tuple[int, list[tuple[str, int, int, float]]]:
        done_episodes = 0
        active = []
        for condition in self.conditions:
            for run in range(self.runs):
                if self.store.run_done(condition, run):
                    done_episodes += self.episodes
                    continue
                path = self.store.live_episodes_file(condition, run)
                if path is None:
                    continue
                try:
                    log = self.store.read_episodes(condition, run, complete_only=False)
                except (SoptaError, ValueError, OSError):
                    continue
                n = len(log["ret"])
                done_episodes += n
                mean = float(log["ret"][-50:].mean()) if n else float("nan")
                active.append((condition, run, n, mean))
        return done_episodes, active

    def _loop(self) -> None:
        from rich.console import Group
        from rich.live import Live
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.text import Text

        total = len(self.conditions) * self.runs * self.episodes
        bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} episodes"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        task = bar.add_task("all runs", total=total)
        with Live(
            console=None, refresh_per_second=2, transient=False, redirect_stderr=False
        ) as live:
            while not self._stop.is_set():
                done, active = self._scan()
                bar.update(task, completed=done)
                lines = [
                    Text(
                        f"  {cond:>12s} run {run:3d}: {n:4d}/{self.episodes} episodes, "
                        f"mean return (last 50) {mean:9.1f}"
                    )
                    for cond, run, n, mean in active[:8]
                ]
                header = [Text(self._message)] if self._message else []
                live.update(Group(*header, bar, *lines))
                self._stop.wait(0.5)
            done, _ = self._scan()
            bar.update(task, completed=done)
            live.update(Group(bar))
