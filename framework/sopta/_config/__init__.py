"""Configuration: safe YAML, the plugin records and hooks, the registry, the experiment models."""
