"""Built-in sopta plugin: qnet (under construction)."""
