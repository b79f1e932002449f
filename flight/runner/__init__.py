"""flight/runner."""
