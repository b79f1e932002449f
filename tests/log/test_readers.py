"""Readers against the real logs in tests/data: PX4 ULog (vs pyulog directly) and the lab's flights."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from flight.log import read_log
from flight.log.metrics import tracking_rms_m

ULOGS = [
    "sample_log_small.ulg",
    "sample_px4_events.ulg",
    "sample_logging_tagged_and_default_params.ulg",
]


@pytest.mark.parametrize("name", ULOGS)
def test_ulog_durations_and_topics_match_pyulog(data_dir: Path, name: str) -> None:
    path = data_dir / "ulog" / name
    ref = ULog(str(path))
    log = read_log(path)
    assert log.format == "ulog"
    assert log.duration_s == pytest.approx(
        (ref.last_timestamp - ref.start_timestamp) / 1e6, abs=1e-9
    )
    expected = {d.name if d.multi_id == 0 else f"{d.name}_{d.multi_id}": d for d in ref.data_list}
    assert set(log.channels) == set(expected)
    assert {
        re.sub(r"_\d+$", "", t) if t not in {d.name for d in ref.data_list} else t
        for t in log.channels
    } == {d.name for d in ref.data_list}
    for topic, data in expected.items():
        frame = log.topics[topic]
        assert len(frame) == len(data.data["timestamp"])
        assert set(frame.columns) == set(data.data) - {"timestamp"}  # every field kept
        t0 = (int(data.data["timestamp"][0]) - ref.start_timestamp) / 1e6
        assert frame.index[0] == pytest.approx(t0)
    att = log.normalized("attitude")
    assert att is not None and np.all(np.abs(att["roll_rad"]) <= np.pi)
    assert log.normalized("mode") is not None


def test_ulog_known_durations(data_dir: Path) -> None:
    # the README's figures: 1174 s, 31 s, 10.8 s
    got = [read_log(data_dir / "ulog" / n).duration_s for n in ULOGS]
    assert got == [
        pytest.approx(1174.06, abs=0.01),
        pytest.approx(31.1, abs=0.1),
        pytest.approx(10.8, abs=0.05),
    ]


def test_ulog_vtol_state_and_battery(data_dir: Path) -> None:
    log = read_log(data_dir / "ulog" / "sample_log_small.ulg")
    vtol = log.normalized("vtol")
    assert vtol is not None and set(vtol["vtol_state"]) <= {
        "MC",
        "FW",
        "TRANSITION_TO_FW",
        "TRANSITION_TO_MC",
    }
    bat = log.normalized("battery")
    assert bat is not None and 20.0 < bat["voltage_v"].median() < 26.0  # 6S pack


def _independent_rms_cm(controller_log: Path) -> np.ndarray:
    """Position minus User Position straight from the text, without the qrbp reader."""
    lines = controller_log.read_text().splitlines()
    names = [c.strip() for c in lines[0].split("] , ", 1)[1].split(",")]
    rows = np.array(
        [[float(v) for v in line.split("] , ", 1)[1].rstrip(", ").split(",")] for line in lines[1:]]
    )
    err = [
        rows[:, names.index(f"Position {a} [m]")] - rows[:, names.index(f"User Position {a} [m]")]
        for a in "xyz"
    ]
    return 100 * np.sqrt(np.mean(np.square(err), axis=1))


def test_lab_hover_tracking_rms(data_dir: Path) -> None:
    """2024-07-23 hover: README says about 2.4 / 1.4 / 4.2 cm (x / y / z).

    Computed as metrics.tracking_rms_m: controller_log.log 'Position x/y/z [m]' against
    'User Position x/y/z [m]', every control tick of the log (10.01 s to 24.00 s, 1400 rows).
    """
    folder = data_dir / "acsl_flight_logs" / "2024_07_23" / "flight_run_13_58_09"
    log = read_log(folder)
    assert log.format == "acsl"
    rms_cm = {k: 100 * v for k, v in tracking_rms_m(log).items()}
    assert rms_cm["x"] == pytest.approx(2.4, abs=0.1)
    assert rms_cm["y"] == pytest.approx(1.4, abs=0.1)
    assert rms_cm["z"] == pytest.approx(4.2, abs=0.1)
    independent = _independent_rms_cm(folder / "MRAC_PID" / "controller_log.log")
    assert [rms_cm[a] for a in "xyz"] == pytest.approx(independent, rel=1e-9)
    ctrl = log.topics["controller"]
    assert (
        len(ctrl) == 1400
        and ctrl.index[0] == pytest.approx(10.0116)
        and ctrl.index[-1] == pytest.approx(24.0016)
    )
    assert "Coefficient of Lift Upper wing [-]" in ctrl.columns  # unknown columns kept
    assert len(log.topics["mocap"]) > 8000
    assert log.metadata["params"]["flight_main_params"]["FlightMainParams"]["mocap"] is True
    assert log.metadata["gains"]["KP_translational"][0][0] == pytest.approx(1.2 * 15.4)  # s * M


def test_lab_forward_flight_x_rms(data_dir: Path) -> None:
    folder = data_dir / "acsl_flight_logs" / "2024_07_25" / "flight_run_21_08_05"
    for path in (folder, folder / "PID_OMEGA" / "controller_log.log", folder / "mocap_log.log"):
        log = read_log(path)
        assert set(log.channels) == {"controller", "mocap"}
        assert 100 * tracking_rms_m(log)["x"] == pytest.approx(14.0, abs=1.0)  # README: about 14 cm


def test_format_detected_from_content_not_extension(data_dir: Path, tmp_path: Path) -> None:
    ulg = tmp_path / "looks_like.mcap"
    shutil.copy(data_dir / "ulog" / "sample_px4_events.ulg", ulg)
    assert read_log(ulg).format == "ulog"
    lab = tmp_path / "renamed.ulg"
    shutil.copy(
        data_dir / "acsl_flight_logs" / "2024_07_23" / "flight_run_13_58_09" / "mocap_log.log",
        lab,
    )
    log = read_log(lab)
    assert log.format == "acsl" and "mocap" in log.channels
