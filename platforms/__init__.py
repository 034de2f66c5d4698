"""Board and host descriptions for the timing model (installed as ``vpld_hw.platforms``)."""
