"""Errors that reach the user as one clear line, never as a traceback."""

from __future__ import annotations

__all__ = ["ConfigError", "ConfigFieldError", "PluginError", "SoptaError", "Terminated"]


class SoptaError(Exception):
    """Base of every error sopta reports to the user (exit status 2, no traceback)."""


class ConfigError(SoptaError):
    """A config file or override is invalid; the message says file:line and the dotted path."""


class ConfigFieldError(ConfigError):
    """A component refuses a value of its own config section while it is built.

    Raised by factories for what a field-by-field model cannot check (a start pose inside a
    wall, a map file that is not a valid polygon). ``field`` is the dotted path inside the
    component's section (``start``, ``laser.beams``); the experiment loader turns it into
    ``config-file:line: agent.world.start: detail``. ``detail`` may name a file and line of
    its own (the map file that holds the bad polygon).
    """

    def __init__(self, field: str, detail: str) -> None:
        super().__init__(f"{field}: {detail}")
        self.field = field
        self.detail = detail


class PluginError(SoptaError):
    """A plugin is missing, broken, or clashes with another."""


class Terminated(KeyboardInterrupt):
    """A run stopped by a signal (SIGTERM, SIGHUP) the way Ctrl-C stops it: the runner ends
    its workers, the store keeps what was committed. The command line exits ``128 + signum``
    (143 for SIGTERM, 129 for SIGHUP), as a process killed by the signal would."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by signal {signum}")
        self.signum = signum
