"""Built-in sopta plugin: gng (under construction)."""
