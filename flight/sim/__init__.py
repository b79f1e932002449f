"""flight/sim."""
