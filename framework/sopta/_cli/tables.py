"""Tables of the CLI: names a user copies into a config or a command are never cut."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["add_name_column"]


def add_name_column(table: Any, header: str, names: Iterable[str], **options: Any) -> None:
    """A column of names (components, conditions, benchmarks) that rich may not shorten to
    ``trajectory_follo...`` nor wrap: it is as wide as its longest name, and the other columns
    (descriptions, numbers) give way when the terminal is narrow."""
    width = max([len(header), *(len(name) for name in names)])
    table.add_column(header, no_wrap=True, min_width=width, overflow="fold", **options)
