"""bench: the thrust/torque stand and the attitude fixtures. Imports flight, never groundstation."""
