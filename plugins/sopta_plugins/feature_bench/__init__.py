"""Built-in sopta plugin: feature_bench (under construction)."""
