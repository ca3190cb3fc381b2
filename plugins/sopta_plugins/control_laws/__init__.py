"""Built-in sopta plugin: control_laws (under construction)."""
