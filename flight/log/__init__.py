"""flight/log."""
