"""The core's own benchmarks (sopta bench agent)."""
