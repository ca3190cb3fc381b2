"""The experiment: the driver, its jobs, the results store, summaries and statistics."""
