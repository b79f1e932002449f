"""The simulated PX4's control allocation and thrust model (pure numpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.link.dds.url import dds_options, with_dds_options
from flight.link.urls import parse_url
from flight.model.mixer import effectiveness_p
from flight.model.params import load_vehicle
from flight.px4sim.allocation import (
    ControlAllocator,
    RotorGeometry,
    effectiveness,
    motor_outputs,
    rotors_from_airframe,
    thrust_model_output,
)


def test_ca_rotor_geometry_gives_the_thesis_effectiveness_in_frame_p() -> None:
    """PX4's rotor effectiveness from CA_ROTOR-style parameters = eq. 3.90 in frame P x CT."""
    params = load_vehicle()
    rotors = rotors_from_airframe(params)
    e = effectiveness(rotors)
    b = effectiveness_p(params)  # [T, Mx, My, Mz] per newton
    ct = rotors[0].ct_n
    assert np.allclose(e[:3], ct * b[1:], atol=1e-9)
    assert np.allclose(e[5], -ct * b[0])  # thrust along -z (up) in FRD
    assert np.allclose(e[3:5], 0.0)
    assert all(r.axis_frd == (0.0, 0.0, -1.0) for r in rotors)


def test_normalization_as_px4_for_a_symmetric_quad_x() -> None:
    alloc = ControlAllocator(rotors_from_airframe(load_vehicle()))
    mix = alloc.mix
    assert np.allclose(mix[:, 5], -1.0)  # unit collective: every motor at full
    assert np.allclose(np.abs(mix[:, 2]), 1.0)  # yaw scaled by its column maximum
    # roll and pitch share one scale: the larger of the two (here pitch's arm is longer, so
    # roll, with the shorter arm, needs the larger commands: +-1/sqrt(2))
    assert np.allclose(np.abs(mix[:, 0]), 1 / math.sqrt(2))
    assert np.all(np.abs(mix[:, 1]) < np.abs(mix[:, 0]))


def test_allocation_hover_moments_and_desaturation() -> None:
    alloc = ControlAllocator(rotors_from_airframe(load_vehicle()))
    e = effectiveness(alloc.rotors)
    assert np.allclose(alloc.allocate([0, 0, 0], [0, 0, -0.5]), 0.5)
    sp = alloc.allocate([0.1, -0.05, 0.02], [0, 0, -0.5])
    wrench = e @ sp
    assert wrench[0] > 0 and wrench[1] < 0 and wrench[2] > 0  # the moments asked for
    assert np.mean(sp) == pytest.approx(0.5, abs=1e-9)  # without saturation thrust is kept
    full = alloc.allocate([0.5, 0.0, 0.0], [0, 0, -1.0])  # saturating: thrust gives way
    assert np.all((full >= 0.0) & (full <= 1.0))
    assert (e @ full)[0] > 0 and np.mean(full) < 1.0
    yaw = alloc.allocate([0.0, 0.0, 1.0], [0, 0, -0.5])
    assert np.all((yaw >= 0.0) & (yaw <= 1.0)) and (e @ yaw)[2] > 0
    assert np.allclose(alloc.allocate([0, 0, 0], [0, 0, 0]), 0.0)


def test_thrust_model_inverts_thr_mdl_fac() -> None:
    u = np.linspace(0.0, 1.0, 11)
    for f in (0.0, 0.3, 0.6, 1.0):
        thrust = (1 - f) * u + f * u * u
        assert np.allclose(thrust_model_output(thrust, f), u, atol=1e-9)
    out = motor_outputs(np.array([0.5, math.nan, -0.3, 2.0]), 0.0)
    assert out.tolist() == [0.5, 0.0, 0.0, 1.0]  # NaN stops, no reversing, clipped


def test_custom_geometry_hexa_is_accepted() -> None:
    angles = np.radians(np.arange(6) * 60.0)
    rotors = [
        RotorGeometry((0.3 * math.cos(a), 0.3 * math.sin(a), 0.0), km_m=0.05 * (-1) ** i)
        for i, a in enumerate(angles)
    ]
    alloc = ControlAllocator(rotors)
    assert np.allclose(alloc.allocate([0, 0, 0], [0, 0, -0.4]), 0.4)


def test_dds_urls_and_options() -> None:
    opts = dds_options(parse_url("dds:3?ns=px4_1&setpoints=motors&px4=1.16&iface=eth0"))
    assert (opts.domain_id, opts.namespace, opts.setpoints) == (3, "/px4_1", "motors")
    assert (opts.px4_version, opts.interface) == ("1.16", "eth0")
    assert str(parse_url("dds:0?ns=/px4_1")) == "dds:0?ns=/px4_1"
    assert with_dds_options("dds:0", setpoints="motors") == "dds:0?setpoints=motors"
    from flight.errors import ConfigError

    for bad, match in (("dds:x", "DOMAIN 0..232"), ("dds:1?px4=1.14", "px4='1.14'"),
                       ("dds:1?foo=1", "unknown option 'foo'"),
                       ("dds:1?ns=a;b", "DDS namespace")):  # fmt: skip
        with pytest.raises(ConfigError, match=match):
            dds_options(parse_url(bad))
    with pytest.raises(ConfigError, match="--setpoints: applies to dds: links only"):
        with_dds_options("sim:", setpoints="motors")
