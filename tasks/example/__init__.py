"""example task data."""
