"""bench/devices."""
