"""groundstation/services."""
