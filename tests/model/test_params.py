"""Vehicle parameter file: defaults of the thesis, inertia derivation, bad files refused."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.model.inertia import estimate_inertia
from flight.model.params import DEFAULT_PATH, load_vehicle, parse_vehicle


def _doc() -> dict:
    return tomllib.loads(DEFAULT_PATH.read_text())


def test_default_vehicle_is_the_thesis_vehicle() -> None:
    p = load_vehicle()
    assert p.mass_kg == 2.4
    assert (p.wings.span_m, p.wings.chord_m, p.wings.area_m2) == (0.75, 0.29, 0.41)
    assert 2.4 < p.wings.aspect_ratio < 3.0
    assert len(p.rotors) == 4
    assert sorted(r.spin for r in p.rotors) == [-1, -1, 1, 1]
    # ~1.8 kgf per rotor (thesis 4.4)
    assert p.rotor_model.thrust_max_n / 9.80665 == pytest.approx(1.81, abs=0.02)


def test_inertia_in_file_matches_its_derivation() -> None:
    p = load_vehicle()
    np.testing.assert_allclose(p.inertia_kgm2, estimate_inertia(p), atol=2e-4)
    assert np.all(np.linalg.eigvalsh(p.inertia_kgm2) > 0)


def _write(tmp_path: Path, doc: dict) -> Path:
    import json

    def dump(d: dict, prefix: str = "") -> list[str]:
        lines, tables = [], []
        for k, v in d.items():
            if isinstance(v, dict) or isinstance(v, list) and v and isinstance(v[0], dict):
                tables.append((k, v))
            else:
                lines.append(f"{k} = {json.dumps(v)}")
        for k, v in tables:
            name = f"{prefix}{k}"
            if isinstance(v, list):
                for item in v:
                    lines.append(f"[[{name}]]")
                    lines += dump(item, name + ".")
            else:
                lines.append(f"[{name}]")
                lines += dump(v, name + ".")
        return lines

    path = tmp_path / "vehicle.toml"
    path.write_text("\n".join(dump(doc)) + "\n")
    return path


def test_round_trip_of_writer_helper(tmp_path: Path) -> None:
    assert load_vehicle(_write(tmp_path, _doc())).mass_kg == 2.4


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["body"].pop("mass_kg"), "body.mass_kg"),
        (lambda d: d["body"].update(mass_kg=-2.4), "body.mass_kg"),
        (lambda d: d["body"].update(mass_kg="2.4 kg"), "body.mass_kg"),
        (lambda d: d["body"].update(mass_g=2400), "body.mass_g"),
        (
            lambda d: d["body"].update(inertia_kgm2=[[0.1, 0, 0], [0, -0.09, 0], [0, 0, 0.07]]),
            "body.inertia_kgm2",
        ),
        (
            lambda d: d["body"].update(inertia_kgm2=[[0.1, 0.2, 0], [0, 0.09, 0], [0, 0, 0.07]]),
            "body.inertia_kgm2",
        ),
        (lambda d: d["body"].update(inertia_kgm2=[[0.1, 0], [0, 0.09]]), "body.inertia_kgm2"),
        (lambda d: d["wings"].update(area_m2=0.41 / 6), "wings.area_m2"),
        (
            lambda d: d["rotor_model"].update(torque_to_thrust_m=0.10),
            "rotor_model.torque_to_thrust_m",
        ),
        (lambda d: d["rotor_model"].pop("time_constant_s"), "rotor_model.time_constant_s"),
        (lambda d: d["rotors"][2].update(spin=1), "rotors"),
        (lambda d: d["rotors"][0].update(spin=0), "rotors[0].spin"),
        (lambda d: d["battery"].update(cells=4.5), "battery.cells"),
        (lambda d: d["aero"].update(body_drag_area_m2=[0.01, -0.1, 0.0]), "aero.body_drag_area_m2"),
        (lambda d: d["pixhawk"].update(moment_channel="px4"), "pixhawk.moment_channel"),
    ],
)
def test_bad_files_are_refused_naming_the_field(tmp_path: Path, mutate, field: str) -> None:
    doc = _doc()
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert str(path) in msg
    assert f"'{field}'" in msg
    assert "\n" not in msg


def test_missing_and_broken_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_vehicle(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("mass_kg = = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_vehicle(bad)


def test_scaled_copy() -> None:
    p = load_vehicle()
    s = p.scaled(mass=1.1, inertia=0.8, aero=1.2)
    assert s.mass_kg == pytest.approx(2.64)
    np.testing.assert_allclose(s.inertia_kgm2, 0.8 * p.inertia_kgm2)
    assert s.aero.force_scale == pytest.approx(1.2)
    assert p.mass_kg == 2.4  # frozen original untouched
    with pytest.raises(ConfigError, match="mass scale"):
        p.scaled(mass=0.0)
    with pytest.raises(ConfigError):
        parse_vehicle({}, "x.toml")
