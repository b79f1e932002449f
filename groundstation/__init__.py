"""groundstation: the viser browser ground station. services/ hold state and logic (no viser)."""
