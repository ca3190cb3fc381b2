"""Built-in sopta plugin: ray_runner (under construction)."""
