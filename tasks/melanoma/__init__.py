"""melanoma task data."""
