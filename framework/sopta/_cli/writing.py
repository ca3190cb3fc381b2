"""Commands other than ``sopta run`` that write into a results directory take its lock."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from .._experiment.store import ResultsStore

__all__ = ["writing_into"]


@contextlib.contextmanager
def writing_into(store: ResultsStore, target: Path | None) -> Iterator[None]:
    """Hold the results directory's lock while a command writes ``target`` inside it (None:
    its figures/), so that it never writes beside a running ``sopta run``; a target outside
    the directory needs no lock."""
    inside = target is None or Path(target).resolve().is_relative_to(store.root.resolve())
    if not inside:
        yield
        return
    store.lock.acquire()  # refuses, naming the holder, while another sopta process writes
    try:
        yield
    finally:
        store.lock.release()
