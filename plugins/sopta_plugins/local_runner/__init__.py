"""Built-in sopta plugin: local_runner (under construction)."""
