"""Normalized view of qrbp logs: P-frame ("quadcopter mode") angles and rates of a tail-sitter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flight.log import read_log
from flight.log.recorder import Recorder
from flight.model.frames import C_P_FROM_J, p_euler_to_quat, quat_to_p_euler


def test_hover_attitude_is_regular_and_matches_frames(tmp_path: Path) -> None:
    angles = [(0.1, -0.2, 0.3), (0.0, 0.0, 0.0), (-0.4, 0.25, -2.0)]
    omega_j = np.array([0.3, -0.1, 0.2])
    path = tmp_path / "hover.mcap"
    with Recorder(path, "flight", {}, {}) as rec:
        for i, (r, p, y) in enumerate(angles):
            q = p_euler_to_quat(r, p, y)
            rec.write(
                "/state", i * 0.01, {"q_wxyz": q.tolist(), "omega_frd_rad_s": omega_j.tolist()}
            )
    log = read_log(path)
    att = log.normalized("attitude").to_numpy()
    for row, (r, p, y) in zip(att, angles):
        assert row == pytest.approx([r, p, y], abs=1e-12)
        assert row == pytest.approx(quat_to_p_euler(p_euler_to_quat(r, p, y)), abs=1e-12)
    rates = log.normalized("rates").to_numpy()
    assert rates[0] == pytest.approx(C_P_FROM_J @ omega_j)
