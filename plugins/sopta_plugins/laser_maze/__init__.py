"""Built-in sopta plugin: laser_maze (under construction)."""
