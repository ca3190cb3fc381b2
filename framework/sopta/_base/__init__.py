"""The foundation every room stands on: errors, input checks, safe state files, warnings."""
