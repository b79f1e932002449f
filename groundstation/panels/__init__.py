"""groundstation/panels."""
