"""flight/link."""
