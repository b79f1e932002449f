"""``qrbp bench fixture ... --connect dds:N``: a fixture protocol over DDS on both setpoint paths,
against the simulated PX4's bridge on the pendulum stand (lockstep)."""

from __future__ import annotations

import json

import pytest

from qrbp.cli import main

from .conftest import DdsSim

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("path", ["thrust-torque", "motors"])
def test_pendulum_balance_over_dds_completes_and_disarms(domain, path, capsys, tmp_path) -> None:
    sim = DdsSim(domain, lockstep=True, stand="pendulum")
    try:
        if path == "motors":
            sim.server.params.set("THR_MDL_FAC", 0.0)
        gains = tmp_path / "g.toml"
        gains.write_text("scale = 1.0\n")
        rc = main(["bench", "fixture", "pendulum-balance", "--connect", sim.url(setpoints=path),
                   "--lockstep", "--duration", "2", "--gains", str(gains), "--out", str(tmp_path),
                   "--no-report", "--json", "--arm"])  # fmt: skip
        out = capsys.readouterr().out
        assert not sim.server.armed
        assert sim.bridge.setpoints_received > 150
    finally:
        sim.stop()
    js = json.loads(out)
    assert rc == 0 and js["outcome"] == "completed", js
    assert js["outputs_zeroed"] and js["disarmed"]
    assert js["max_error_deg"]["roll"] < 2.0 and js["max_error_deg"]["yaw"] < 2.0
