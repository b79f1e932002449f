"""flight: vehicle knowledge (model, controllers, trajectories, simulator, link, runner, logs).

Imports nothing from ``bench`` or ``groundstation`` (enforced by tests/test_architecture.py).
"""
