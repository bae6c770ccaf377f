"""Environment wrappers that return the same observation dict as the demonstration files."""
