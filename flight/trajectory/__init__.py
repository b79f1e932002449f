"""flight/trajectory."""
