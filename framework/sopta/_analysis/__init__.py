"""Analysis of results: inspect, diagnostics, planning, the option graph and the figures."""
