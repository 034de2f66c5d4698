"""7x5 character recognition A-Z (thesis section 5.1): font, fitness, controllers, evolution."""
