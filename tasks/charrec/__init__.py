"""charrec task data."""
