"""hexapod task data."""
