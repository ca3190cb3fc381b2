"""The experiment a results directory recorded, for the commands that rebuild its world.

``sopta plan``, ``sopta plot`` and ``sopta map`` rebuild a run's world (its map) long after
the run. They use what ``experiment.json`` recorded, never the current directory or the map
as it is now: relative input paths resolve against the config's directory as it was resolved
when the experiment ran (``config_dir``), and every input file must still have the sha256
recorded for it. A map edited, moved or deleted since is refused, naming the file: a plan or
a figure drawn on another map would be silently wrong.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._base.errors import SoptaError
from .store import ResultsStore, file_sha256

__all__ = ["recorded_config_dir", "recorded_experiment"]


def recorded_config_dir(meta: dict[str, Any]) -> Path:
    """The directory the experiment's relative input paths were resolved against.

    ``config_dir`` (absolute) when experiment.json has it; for directories written before it
    was recorded, the one the recorded absolute path of an input and its relative name imply;
    else the config file's directory."""
    if isinstance(meta.get("config_dir"), str):
        return Path(meta["config_dir"])
    for name, entry in (meta.get("inputs") or {}).items():
        path = Path(str(entry.get("path", ""))) if isinstance(entry, dict) else None
        relative = Path(name)
        if path is not None and path.is_absolute() and not relative.is_absolute():
            if path.parts[-len(relative.parts) :] == relative.parts:
                return Path(*path.parts[: -len(relative.parts)])
    config_file = meta.get("config_file")
    return Path(config_file).resolve().parent if config_file else Path.cwd()


def recorded_experiment(store: ResultsStore, command: str) -> tuple[dict[str, Any], Path]:
    """experiment.json (checked) and the config directory its world is rebuilt from, after
    checking every recorded input file against its recorded sha256; ``command`` names the
    verb in the refusal."""
    meta = store.read_experiment()
    for name, entry in sorted(meta.get("inputs", {}).items()):
        if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str):
            raise SoptaError(f"{store.experiment_file}: damaged: input {name} has no sha256")
        path = Path(str(entry.get("path") or name))
        if not path.is_absolute():
            path = recorded_config_dir(meta) / path
        try:
            sha = file_sha256(path)
        except OSError:
            raise SoptaError(
                f"{path}: input file {name} (named in {entry.get('field')}) of the experiment "
                f"in {store.root} is missing; {command} rebuilds the world from it. Restore it"
            ) from None
        if sha != entry["sha256"]:
            raise SoptaError(
                f"{path}: input file {name} (named in {entry.get('field')}) changed since the "
                f"experiment in {store.root} ran (sha256 {entry['sha256'][:12]} -> {sha[:12]}); "
                f"{command} would work on another world than its runs learned in. Restore it"
            )
    return meta, recorded_config_dir(meta)
