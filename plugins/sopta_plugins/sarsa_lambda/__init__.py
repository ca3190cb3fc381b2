"""Built-in sopta plugin: sarsa_lambda (under construction)."""
