"""Warnings on the command line point at the user's config file, not at framework lines.

A warning raised while ``sopta run`` works on a config (low exploration coverage, say) is about
that config, so it is shown as ``sopta: warning: CONFIG: message [Category]`` rather than with
the line of sopta or of a plugin that happened to raise it. Worker processes learn the config
from the environment (:data:`SOURCE_ENV`) and show their warnings the same way. Set
``SOPTA_DEBUG=1`` to see Python's usual form, with the raising file and line.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any, TextIO

__all__ = ["SOURCE_ENV", "format_cli_warnings", "point_warnings_at", "point_warnings_at_env"]

#: the config file warnings are about, for worker processes
SOURCE_ENV = "SOPTA_WARNINGS_SOURCE"
_python_showwarning = warnings.showwarning


def format_cli_warnings() -> None:
    """Show warnings as ``sopta: warning: message [Category]`` (the command line's form)."""
    _install()


def point_warnings_at(source: str) -> None:
    """Show every later warning of this process (and of workers it starts) as about ``source``."""
    os.environ[SOURCE_ENV] = source
    _install()


def point_warnings_at_env() -> None:
    """In a worker: do as the parent said through :data:`SOURCE_ENV`, if it said anything."""
    if os.environ.get(SOURCE_ENV) and warnings.showwarning is not _show:
        _install()


def _install() -> None:
    if not os.environ.get("SOPTA_DEBUG"):
        warnings.showwarning = _show


def _show(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    text = str(message)
    source = os.environ.get(SOURCE_ENV)
    if text.startswith("sopta: "):  # the registry's own: about plugins, not about the config
        text, source = text.removeprefix("sopta: "), None
    where = f"{source}: " if source else ""
    stream: Any = file if file is not None else sys.stderr
    try:
        stream.write(f"sopta: warning: {where}{text} [{category.__name__}]\n")
    except OSError:  # stderr closed: warnings must never fail a run
        pass
