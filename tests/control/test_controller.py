"""The combined controller: gain sets, state round trip, mode switch, saturation, closed loop."""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flight.control import RobustOptions, build_controller
from flight.control.gains import GAINS_DIR, load_gain_set, parse_gain_set
from flight.control.mode_switch import BIPLANE, QUAD, ModeState, next_mode
from flight.errors import ConfigError
from flight.model.frames import hover_quat, p_euler_to_quat
from flight.types import Setpoint, StateEstimate


def _est(t: float, pos=(0.0, 0.0, -1.0), q=None, omega=(0.0, 0.0, 0.0)) -> StateEstimate:
    return StateEstimate(
        t, np.array(pos, float), np.zeros(3), hover_quat() if q is None else q, np.array(omega)
    )


SP = Setpoint(0.0, np.array([0.0, 0.0, -1.0]))


# ------------------------------------------------------------------------------- gain sets
def test_gain_sets_load_appendix_a() -> None:
    hover, forward = load_gain_set("hover"), load_gain_set("forward")
    # eq. A.1's z row is kept in the transition set; the hover set's z row is a documented
    # DEFAULT (stiffer, hover.toml: z RMS 2.08 -> 1.45 cm on the heavier vehicle)
    assert load_gain_set("transition").longitudinal.k_x[2, 2] == pytest.approx(77.4597)
    assert hover.longitudinal.k_x[2, [2, 6, 8]] == pytest.approx([100.0, 70.0, 21.6])
    assert hover.longitudinal.k_x[1, 1] == pytest.approx(4.4721)  # eq. A.1, x row
    assert forward.longitudinal.k_x[2, 2] == pytest.approx(100.0)  # eq. A.2
    assert hover.lateral.quad.k_p_phi == pytest.approx(0.80)
    assert np.all(forward.longitudinal.gamma_lqr == 0)  # "Forward": adaptation 0
    assert load_gain_set("pendulum").name == "pendulum"


def _doc(name: str = "hover") -> dict:
    return tomllib.loads((GAINS_DIR / f"{name}.toml").read_text())


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (
            lambda d: d["longitudinal"].update(k_x=[[1.0, 2.0]]),
            r"longitudinal\.k_x: expected shape",
        ),
        (lambda d: d["lateral"].update(k_p_a=-1.0), r"lateral\.k_p_a"),
        (
            lambda d: d["lateral"]["quad"].update(a_dyn_ref=[[1.0, 0.0], [0.0, -1.0]]),
            r"lateral\.quad\.a_dyn_ref: expected a Hurwitz",
        ),
        (
            lambda d: d["mode_switch"].update(to_quad_above_rad=0.1),
            r"mode_switch\.to_quad_above_rad",
        ),
        (lambda d: d["mode_switch"].update(adaptive_policy="forget"), r"adaptive_policy"),
        (lambda d: d["longitudinal"].update(gain=1.0), r"longitudinal\.gain: unknown field"),
        (lambda d: d["model"].pop("cd0"), r"model\.cd0: missing"),
    ],
)
def test_bad_gain_set_names_the_field(mutate, needle: str) -> None:
    d = _doc()
    mutate(d)
    with pytest.raises(ConfigError, match=needle):
        parse_gain_set(d, "g.toml")


def test_unknown_gain_set_and_rate_range() -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_gain_set("nope")
    with pytest.raises(ConfigError, match="50..400"):
        build_controller(rate_hz=20)
    with pytest.raises(ConfigError, match="unknown controller"):
        build_controller(name="pid")
    assert build_controller(rate_hz=400).rate_hz == 400


# ------------------------------------------------------------------------- state round trip
def test_state_round_trip_through_json() -> None:
    a = build_controller()
    a.reset(_est(0.0), SP)
    rng = np.random.default_rng(1)
    for i in range(30):
        a.update(_est(i * 0.01, pos=(0.02, -0.01, -0.95), omega=rng.normal(size=3) * 0.1), SP)
    text = json.dumps(a.state_dict())
    b = build_controller()
    b.load_state_dict(json.loads(text))
    assert json.dumps(b.state_dict()) == text
    for i in range(5):
        est = _est(0.3 + i * 0.01, pos=(0.03, 0.0, -0.9), omega=(0.1, -0.2, 0.05))
        oa, ob = a.update(est, SP), b.update(est, SP)
        assert oa.inputs == ob.inputs
    assert np.linalg.norm(a.state.longitudinal.k_tilde) > 0  # adaptation did run


def test_state_dict_missing_field_is_named() -> None:
    a = build_controller()
    a.reset(_est(0.0), SP)
    d = a.state_dict()
    del d["longitudinal"]["k_tilde"]
    with pytest.raises(ConfigError, match="longitudinal.k_tilde missing"):
        build_controller().load_state_dict(d)


# ------------------------------------------------------------------------------ mode switch
GS = load_gain_set("hover").mode_switch


def test_mode_switch_hysteresis_no_chatter_at_a_threshold() -> None:
    st = ModeState()
    # the pitch dithers around the biplane threshold: exactly one switch
    pitches = [GS.to_biplane_below_rad + 0.01 * (-1) ** k for k in range(400)]
    modes = []
    for p in pitches:
        st = next_mode(GS, st, p, 0.01)
        modes.append(st.mode)
    assert st.switches == 1 and modes[-1] == BIPLANE
    # between the thresholds nothing happens
    for _ in range(300):
        st = next_mode(GS, st, 0.5 * (GS.to_biplane_below_rad + GS.to_quad_above_rad), 0.01)
    assert st.mode == BIPLANE and st.switches == 1
    st = next_mode(GS, st, GS.to_quad_above_rad + 0.01, 0.01)
    assert st.mode == QUAD and st.switches == 2


def test_mode_switch_dwell_time() -> None:
    st = next_mode(GS, ModeState(), 0.1, 0.01)
    assert st.mode == BIPLANE
    t = 0.0
    while st.mode == BIPLANE:  # commanded back at once: held for the dwell time
        st = next_mode(GS, st, 1.2, 0.01)
        t += 0.01
    assert t == pytest.approx(GS.dwell_s, abs=0.011)


def test_single_threshold_without_hysteresis_is_refused() -> None:
    d = _doc()
    d["mode_switch"]["to_quad_above_rad"] = d["mode_switch"]["to_biplane_below_rad"]
    with pytest.raises(ConfigError, match="hysteresis"):
        parse_gain_set(d, "g.toml")


def _cross_switch(policy: str) -> tuple[float, float, int]:
    gains = load_gain_set("hover")
    gains = replace(gains, mode_switch=replace(gains.mode_switch, adaptive_policy=policy))
    c = build_controller(gain_set=gains)
    c.reset(_est(0.0), SP)
    rng = np.random.default_rng(2)
    for i in range(100):  # hover, excite the rate loop so K_dyn adapts
        c.update(_est(i * 0.01, omega=rng.normal(size=3) * 0.3), SP)
    before = float(np.linalg.norm(c.state.k_dyn))
    q_bi = p_euler_to_quat(0.0, math.radians(-80.0), 0.0)  # nose 10 deg above the horizon
    c.update(_est(1.0, q=q_bi, omega=(0.2, 0.0, 0.1)), SP)
    return before, float(np.linalg.norm(c.state.k_dyn)), c.state.mode.switches


def test_adaptive_states_at_a_switch_keep_and_reset_policies() -> None:
    before, after, n = _cross_switch("keep")
    assert n == 1 and before > 0 and after == pytest.approx(before, rel=0.2)
    before, after, n = _cross_switch("reset_rotational")
    assert n == 1 and before > 0 and after == 0.0


# ------------------------------------------------------------------------------ saturation
def test_saturation_is_reported() -> None:
    c = build_controller()
    c.reset(_est(0.0), SP)
    upside_down = p_euler_to_quat(math.pi, 0.0, 0.0)  # thrust axis pointing down
    out = c.update(_est(0.01, q=upside_down), SP)
    assert "thrust_split" in out.saturated
    assert out.inputs.is_finite()
    assert 0.0 <= out.inputs.u1 <= 1.0 and all(
        abs(v) <= 0.5 for v in (out.inputs.u2, out.inputs.u3, out.inputs.u4)
    )


def test_negative_appendix_a_derivative_gain_is_anti_damping() -> None:
    """Why the gain files use |K_dphi|: the roll-about-thrust loop of eq. 3.76/3.86 in hover,
    I_x phi'' = -K_p e - K_d (p - p_cmd), p_cmd = -k_kin e, is unstable with K_d = -0.10."""
    g = load_gain_set("hover").lateral
    i_x = 0.1234
    for k_d, stable in ((-0.10, False), (g.quad.k_d_phi, True)):
        kp_eff = g.quad.k_p_phi + k_d * g.k_p_kin_phi
        poles = np.roots([i_x, k_d, kp_eff])
        assert bool(np.max(poles.real) < 0) == stable


def test_robust_options_switchable_in_the_controller() -> None:
    robust = RobustOptions(
        projection=True, projection_bound=0.05, dead_zone=True, e_modification=True
    )
    c = build_controller(robust=robust)
    assert c.params.robust.projection and c.params.longitudinal.robust.projection
    c.reset(_est(0.0), SP)
    rng = np.random.default_rng(3)
    for i in range(300):
        c.update(_est(i * 0.01, pos=tuple(rng.normal(size=3) * 0.2), omega=rng.normal(size=3)), SP)
    for k in (c.state.longitudinal.k_tilde, c.state.k_dyn, c.state.lat_k):
        assert np.all(np.linalg.norm(k, axis=0) <= 0.05 + 1e-9)
    assert not build_controller().params.robust.any  # off by default


def test_baseline_has_no_adaptation() -> None:
    c = build_controller(name="baseline")
    c.reset(_est(0.0), SP)
    for i in range(50):
        c.update(_est(i * 0.01, pos=(0.1, 0.1, -0.9), omega=(0.1, 0.1, 0.1)), SP)
    assert np.all(c.state.longitudinal.k_tilde == 0) and np.all(c.state.k_dyn == 0)


APPENDIX_A = Path(__file__).resolve().parents[2] / "docs" / "thesis" / "appendix-a.md"


def _appendix_a_magnitudes() -> set[float]:
    """|value| of every entry of the two parameter tables of Appendix A.1 (the excerpt's lines
    ``NNNN| name<TAB>hover<TAB>forward``; ``$1 \\cdot 10^{-3}$`` is 1e-3)."""
    values = set()
    for line in APPENDIX_A.read_text().splitlines():
        cells = line.partition("| ")[2].split("\t")
        for cell in cells[1:] if len(cells) == 3 else []:
            m = re.fullmatch(r"\$?(-?[\d.]+)(?: \\cdot 10\^\{(-?\d+)\})?\$?", cell.strip())
            if m:
                values.add(round(abs(float(m[1]) * 10 ** int(m[2] or 0)), 9))
    return values


def test_gain_files_are_documented() -> None:
    """Every value a gain file marks ``# Appendix A`` is printed in the thesis's Appendix A.1
    (magnitudes: the sign of K_dphi is a documented decision); the rest are marked DEFAULT."""
    thesis = _appendix_a_magnitudes()
    assert {0.15, 30.0, 5.0, 1.5, 0.06, 1.12, 0.25, 0.8, 0.1, 3e-3, 2e-3, 1e-3, 1e-2} <= thesis
    checked = 0
    for path in GAINS_DIR.glob("*.toml"):
        text = path.read_text()
        assert "DEFAULT" in text and "Appendix A" in text, path
        for line in text.splitlines():
            code, _, comment = line.partition("#")
            if not comment.strip().startswith("Appendix A") or "=" not in code:
                continue
            value = tomllib.loads(code)
            for number in np.ravel(list(value.values())):
                assert round(abs(float(number)), 9) in thesis, f"{path.name}: {line}"
                checked += 1
    assert checked > 100
