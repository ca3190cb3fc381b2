"""Built-in sopta plugin: random_walk (under construction)."""
