"""bench/plans."""
