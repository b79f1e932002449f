"""``qrbp bench thrust --connect dds:N`` against ``qrbp sim --stand thrust --dds-domain N`` in its
own process, as on the laboratory's stand: the U1 sweep as thrust setpoints through PX4's
allocator, parameters over the MAVLink link beside the bridge."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[3]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def qrbp(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "qrbp", *args], capture_output=True, text=True,
                          env=ENV, timeout=timeout)  # fmt: skip


def test_thrust_sweep_over_dds_like_hardware(domain: int, tmp_path: Path) -> None:
    sim = subprocess.Popen(
        [sys.executable, "-m", "qrbp", "sim", "--stand", "thrust", "--connect", "udpin:127.0.0.1:0",
         "--can", "socketcand:127.0.0.1:0", "--dds-domain", str(domain), "--json",
         "--duration", "150"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    try:
        desc = json.loads(sim.stdout.readline())  # type: ignore[union-attr]
        can_url = None
        deadline = time.monotonic() + 60
        while can_url is None and time.monotonic() < deadline:
            line = sim.stderr.readline()  # type: ignore[union-attr]
            if "load cells of rig" in line:
                can_url = line.strip().rsplit(" ", 1)[-1]
        assert can_url
        sweep = ["--can", can_url, "--arm", "--settle", "0.2", "--average", "0.2",
                 "--directions", "up", "--thrust-u1", "0.2,0.4,0.6,0.8", "--json", "--no-plots"]  # fmt: skip
        # without a MAVLink link beside the bridge: the stand's parameter step says what is missing
        bare = qrbp("bench", "thrust", "--connect", f"dds:{domain}", *sweep,
                    "--out", str(tmp_path / "bare"))  # fmt: skip
        assert bare.returncode != 0
        assert "not on PX4 v1.15's DDS bridge" in bare.stderr + bare.stdout
        assert "Traceback" not in bare.stderr
        side = f"udpout:127.0.0.1:{desc['ports'][0]}"
        r = qrbp("bench", "thrust", "--connect", f"dds:{domain}?mavlink={side}", *sweep,
                 "--out", str(tmp_path / "r"))  # fmt: skip
        assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-2000:])
        doc = json.loads(r.stdout)
        assert doc["status"] == "completed" and doc["points"] == 4
        m = doc["maps"]["U1"]
        assert 0.0 < m["valid_range"][0] < m["valid_range"][1] < 71.0
    finally:
        sim.send_signal(signal.SIGINT)
        sim.communicate(timeout=30)
