"""The runtime: the interfaces, options and their context, the causal map and the episode loop."""
