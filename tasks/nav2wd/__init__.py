"""nav2wd task data."""
