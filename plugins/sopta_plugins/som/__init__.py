"""Built-in sopta plugin: som (under construction)."""
