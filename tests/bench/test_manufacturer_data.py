"""The manufacturer's propeller data behind the Fig. 4.1b comparison (tests/data/props)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.fitting.plots import manufacturer_thrust_n


def test_apc_7x4p5_is_between_7x4e_and_7x5e(data_dir: Path) -> None:
    # tests/data/props/README.md: at 10 000 rpm the 7x4E gives 4.25 N and the 7x5E 4.78 N; a 7x4.5
    # is taken half-way. 10 000 rpm = 1200 KV x 25 V x 1/3.
    u = np.array([0.0, 1.0 / 3.0, 1.0])
    thrust = manufacturer_thrust_n(u, data_dir / "props", kv_rpm_per_v=1200.0, voltage_v=25.0)
    assert thrust[1] == pytest.approx(0.5 * (4.25 + 4.78), abs=0.03)
    assert thrust[0] < 0.1 < thrust[1] < thrust[2]
