"""Rig descriptions: the shipped rigs load, inconsistent ones are refused with the field named."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from bench.rig import RIGS_DIR, load_rig, parse_rig
from flight.errors import ConfigError


def raw(name: str = "sim-4cell") -> dict:
    return tomllib.loads((RIGS_DIR / f"{name}.toml").read_text())


def test_default_rigs_load() -> None:
    sim = load_rig("sim-4cell")
    assert sim.layout == "per-rotor" and len(sim.cells) == 8
    assert {c.rotor for c in sim.cells_for("thrust")} == {1, 2, 3, 4}
    lever = load_rig("thesis-lever")
    assert lever.layout == "moved"
    thrust = lever.cell(3, "thrust")
    torque = lever.cell(1, "torque")
    assert thrust is not None and torque is not None
    # thesis Ch. 4.2.1: 0.28 m thrust arm (scale reads thrust), 0.085 m torque arm
    assert thrust.quantity_from_force(5.0) == pytest.approx(5.0)
    assert torque.quantity_from_force(2.0) == pytest.approx(0.17)
    assert torque.force_from_quantity(torque.quantity_from_force(1.3)) == pytest.approx(1.3)


def test_counts_to_force() -> None:
    cell = load_rig("sim-4cell").cells[0]
    assert cell.force_n(1000 + cell.zero_counts) == pytest.approx(1000 * 9.80665e-4)


def test_missing_file_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nope.toml"):
        load_rig(tmp_path / "nope.toml")


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda r: r["cell"][1].__setitem__("can_id", r["cell"][0]["can_id"]), "used by more"),
        (lambda r: r["cell"].pop(2), "no thrust cell for rotor"),
        (lambda r: r["battery"].__setitem__("min_v", 18.0), "battery"),
        (lambda r: r["limits"].__setitem__("max_thrust_n", 80.0), "capacity_n"),
        (lambda r: r["timing"].__setitem__("settle_s", -1), "timing.settle_s"),
        (lambda r: r["timing"].__setitem__("average_s", "long"), "expected a number"),
        (lambda r: r["rig"].__setitem__("layout", "ring"), "rig.layout"),
        (lambda r: r["cell"][0].__setitem__("rotor", 9), "outside 1..4"),
        (lambda r: r["cell"][0].__setitem__("axis", "sideways"), r"cell\[0\].axis"),
        (lambda r: r["cell"][0].pop("can_id"), r"missing field cell\[0\].can_id"),
        (lambda r: r["timing"].__setitem__("stale_after_s", 0.01), "two CAN frames"),
        (lambda r: r["cell"][0].__setitem__("newton_per_count", 0.0), "non-zero"),
    ],
)
def test_inconsistent_rigs_refused(mutate, message: str) -> None:
    r = raw()
    mutate(r)
    with pytest.raises(ConfigError, match=message):
        parse_rig(r, "x.toml")


def test_moved_rig_needs_rotor_zero() -> None:
    r = raw("thesis-lever")
    r["cell"][0]["rotor"] = 2
    with pytest.raises(ConfigError, match="rotor = 0"):
        parse_rig(r, "lever.toml")


def test_bad_toml_names_file(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("[rig\nname=")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_rig(p)
