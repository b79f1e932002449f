"""flight/model."""
