"""LiPo battery with internal resistance: open-circuit voltage by state of charge, load sag."""

from __future__ import annotations

import numpy as np

from flight.model.params import BatteryParams


def open_circuit_v(b: BatteryParams, charge: float) -> float:
    """Pack open-circuit voltage at state of charge ``charge`` (0..1): flat middle, steep tail."""
    s = float(np.clip(charge, 0.0, 1.0))
    shape = 0.6 * s + 0.4 * (1.0 - (1.0 - s) ** 8)
    return b.cells * (b.cell_empty_v + (b.cell_full_v - b.cell_empty_v) * shape)


def bus_voltage_v(b: BatteryParams, charge: float, power_w: float) -> float:
    """Bus voltage delivering ``power_w``: V = V_oc - R I with I = P / V (the larger root).

    Beyond the pack's maximum power (V_oc^2 / 4R) the voltage collapses to V_oc / 2.
    """
    v_oc = open_circuit_v(b, charge)
    r = b.internal_resistance_ohm
    disc = v_oc * v_oc - 4.0 * r * max(power_w, 0.0)
    return 0.5 * (v_oc + np.sqrt(max(disc, 0.0)))
