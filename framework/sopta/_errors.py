"""Errors that reach the user as one clear line, never as a traceback."""

from __future__ import annotations

__all__ = ["ConfigError", "PluginError", "SoptaError"]


class SoptaError(Exception):
    """Base of every error sopta reports to the user (exit status 2, no traceback)."""


class ConfigError(SoptaError):
    """A config file or override is invalid; the message says file:line and the dotted path."""


class PluginError(SoptaError):
    """A plugin is missing, broken, or clashes with another."""
