"""flight/control."""
