"""bench/fitting."""
