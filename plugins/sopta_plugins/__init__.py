"""The built-in sopta plugins, one sub-package per plugin, each registered by entry point."""
