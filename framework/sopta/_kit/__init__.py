"""The plugin author's kit behind sopta.testing: conformance checks and fakes."""
