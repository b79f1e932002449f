"""A malformed, folding (non-monotonic over what the flight needs) or unknown-version calibration is
refused in one line before anything arms: ``qrbp fly`` does not even open the vehicle, ``qrbp
simulate`` flies nothing, the ground station's arm check names it and arming is refused."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import flight.connect
from flight.control.calibration_file import load_calibration
from flight.control.coverage import check_coverage, wrench_needs
from flight.errors import CalibrationError
from flight.model.params import load_vehicle
from flight.trajectory.profiles import get_profile
from qrbp.cli import main as qrbp_main


def _fold_u1_at_20_n(doc: dict[str, Any]) -> None:
    """U1 = 0.05 T - 0.00125 T^2 peaks at 20 N; declared honestly monotonic on [0, 19.9] N, so
    the file itself is valid, but hover needs about 18-31 N where the map folds back."""
    u1 = doc["maps"]["U1"]
    u1.update(coefficients=[0.0, 0.05, -0.00125], valid_range=[0.0, 40.0])
    u1["monotonic_range"] = [0.0, 19.9]


def _decreasing_u1(doc: dict[str, Any]) -> None:
    """U1 = 0.9 - 0.01 T: strictly monotonic (a valid file), but more thrust commands less."""
    doc["maps"]["U1"].update(coefficients=[0.9, -0.01, 0.0])


BAD: dict[str, tuple[Callable[[dict[str, Any]], None], str]] = {
    "decreasing U1": (_decreasing_u1, "maps.U1: decreasing over the needed thrust_n range"),
    "malformed": (
        lambda d: d["maps"]["U2"].__setitem__("coefficients", "fast"),
        "maps.U2.coefficients: expected a list of numbers",
    ),
    "missing map": (lambda d: d["maps"].pop("U3"), "maps: missing U3"),
    "unknown version": (
        lambda d: d.__setitem__("schema_version", 7),
        "schema_version: expected 1, got 7",
    ),
    "not monotonic where needed": (
        _fold_u1_at_20_n,
        "maps.U1: not monotonic over the needed thrust_n range",
    ),
}


def test_the_folding_file_is_itself_valid(bad_calibration) -> None:
    cal = load_calibration(bad_calibration(_fold_u1_at_20_n))  # passes the format's checks
    v = load_vehicle()
    needs = wrench_needs(get_profile("hover"), v.mass_kg, v.inertia_kgm2)
    lo, hi = needs.ranges["U1"]
    assert lo < v.mass_kg * 9.80665 < hi  # hover thrust m g inside the needed range
    coverage = check_coverage(cal, needs)
    assert coverage.refusals and "maps.U1" in coverage.refusals[0]
    assert any(w.startswith("U1:") for w in coverage.warnings)  # and beyond its domain


def test_the_default_calibration_covers_hover() -> None:
    v = load_vehicle()
    needs = wrench_needs(get_profile("hover"), v.mass_kg, v.inertia_kgm2)
    assert check_coverage(load_calibration(), needs).refusals == ()


@pytest.mark.parametrize("case", sorted(BAD))
def test_fly_refuses_before_opening_the_vehicle(
    case: str, bad_calibration, capsys, monkeypatch
) -> None:
    mutate, needle = BAD[case]
    path = bad_calibration(mutate)
    opened: list[str] = []
    real_open = flight.connect.open_vehicle

    def spy(url: str, *args: Any, **kwargs: Any) -> Any:
        opened.append(url)
        return real_open(url, *args, **kwargs)

    monkeypatch.setattr(flight.connect, "open_vehicle", spy)
    code = qrbp_main(["fly", "--arm", "--connect", "sim:", "--calibration", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert (
        len(err) == 1
        and re.match(rf"qrbp( fly)?: error: (--calibration: )?{re.escape(str(path))}: ", err[0])
        and needle in err[0]
    )
    assert "Traceback" not in err[0]
    assert opened == []  # refused before any vehicle was even opened, let alone armed


@pytest.mark.parametrize("case", sorted(BAD))
def test_simulate_refuses(case: str, bad_calibration, capsys, tmp_path: Path) -> None:
    mutate, needle = BAD[case]
    out = tmp_path / "sim.mcap"
    code = qrbp_main(["simulate", "--calibration", str(bad_calibration(mutate)), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0]
    assert not out.exists()


def test_simulate_refuses_a_calibration_for_the_cascaded_controller(capsys) -> None:
    from flight.control.calibration_file import default_calibration_path

    cal = str(default_calibration_path())
    code = qrbp_main(["simulate", "--controller", "cascaded", "--calibration", cal])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "flies no thrust maps" in err[0]


def test_ground_station_picker_refuses_an_unusable_file(bad_calibration, tmp_path) -> None:
    from groundstation.services.calibrations import CalibrationCatalog

    catalog = CalibrationCatalog(tmp_path / "calib_data")
    with pytest.raises(CalibrationError, match="schema_version: expected 1, got 7"):
        catalog.select(bad_calibration(BAD["unknown version"][0]))
    assert catalog.selected is None
