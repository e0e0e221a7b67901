"""The reader's error (no dependency)."""


class RunLogError(Exception):
    """A run log cannot be opened or read (message names the file and the problem)."""
