"""Gain sets (hand-edited TOML in ``flight/control/gains/``) loaded into frozen dataclasses.

``hover.toml`` and ``forward.toml`` are thesis Appendix A (tables and eq. A.1, A.2);
``pendulum.toml`` is the inverted-pendulum stand set (Sec. 4.3.3: the steel stand's gains went
to flight "with minor changes", so it is the hover set with the position loops unused and a
stiffer pitch loop). What Appendix A leaves out has documented defaults in each file (the
reference models of the rate loop, Q matrices, theta_max, the mode-switch thresholds, the
controller's own aerodynamic model).

Every field is validated; an error names the file and the dotted field and says what was expected.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError

Mat = NDArray[np.float64]
GAINS_DIR = Path(__file__).resolve().parent / "gains"
ADAPTIVE_POLICIES = ("keep", "reset_rotational")


@dataclass(frozen=True)
class LongitudinalGains:
    """Sec. 3.5.1 / Appendix A, longitudinal table and eq. A.1-A.2."""

    epsilon_x_n: float
    epsilon_z_n: float
    theta_max_rad: float
    """theta_max of eq. 3.56 (thrust magnitude)."""
    split_theta_max_rad: float
    """theta_max of eq. 3.57-3.58 (beyond it only the pitch moment is produced)."""
    k_x: Mat
    """(3, 9): rows theta, x, z; columns [e_I(theta, x, z), theta, q, x, z, xdot, zdot]."""
    gamma_lqr: Mat
    """(3,) Gamma_theta, Gamma_x, Gamma_z."""
    gamma_regressor: Mat
    """(7,) Gamma_Phi,1..7."""
    q_y_diag: Mat
    """(9,) diagonal of Q_y (eq. 3.55)."""


@dataclass(frozen=True)
class RateLoopGains:
    """PD gains of eq. 3.86 for one mode."""

    k_p_phi: float
    k_d_phi: float
    k_p_psi: float
    k_d_psi: float
    a_dyn_ref: Mat
    """(2, 2) Hurwitz reference model of the rates (eq. 3.83)."""


@dataclass(frozen=True)
class LateralGains:
    """Sec. 3.5.2 / Appendix A, lateral table."""

    epsilon_y_n: float
    epsilon_z_n: float
    k_p_a: float
    k_d_a: float
    k_p_kin_phi: float
    k_p_kin_psi: float
    biplane: RateLoopGains
    """mode 1."""
    quad: RateLoopGains
    """mode 2."""
    gamma_lat: Mat
    """(3,)."""
    gamma_lat_bias: float
    """rate of the constant entry added to eq. 3.61's regressor (DEFAULT, see lateral.py)."""
    gamma_dyn: Mat
    """(4,) p, r, rho_cmd_p, rho_cmd_r."""
    q_y_diag: Mat
    q_dyn_diag: Mat
    theta_trim_biplane_rad: float
    gamma_dyn_bias: float = 0.0
    """rate of the constant entry added to eq. 3.87's regressor (the moment bias of a rotor
    fault or a CG offset; DEFAULT, not in the thesis; 0 = the thesis's law)."""
    dyn_projection_nm: float = 0.0
    """projection bound of each column of K_dyn (0 = off): keeps the adaptive moment bounded."""
    dyn_biplane_regressor: str = "full"
    """"full": eq. 3.87's regressor in biplane mode too; "bias": only the constant entry there;
    "off": the rate loop adapts in quadcopter mode only (K_dyn held wing-borne)."""


@dataclass(frozen=True)
class ModeSwitchGains:
    """Quad/biplane switch with hysteresis and dwell (docs/thesis-decisions.md, mode switch)."""

    to_biplane_below_rad: float
    to_quad_above_rad: float
    dwell_s: float
    adaptive_policy: str
    to_biplane_min_speed_m_s: float = 0.0
    """biplane mode is entered only at this airspeed or more (0: pitch alone decides)."""


@dataclass(frozen=True)
class ModelEstimate:
    """The controller's own (uncertain) aerodynamic model: hats of eq. 3.43-3.44, 3.48, 3.68."""

    cl_alpha_per_rad: float
    cl_stall_rad: float
    cd0: float
    cd90: float
    cm0: float
    cm_alpha_per_rad: float
    lateral_cd: Mat
    """(3,) [C_D, C_S, C_L] of eq. 3.60 (body x, y, z drag coefficients)."""


@dataclass(frozen=True)
class Limits:
    """Command limits the thesis does not have (a flying implementation needs them).

    position_error_max_m : each position error fed to the loops is clipped to this (a step of the
        command, such as the forward flight's 6 m, becomes an approach at a bounded speed); the
        output integral of a clipped axis is frozen (anti-windup).
    horizontal_accel_max_m_s2 : |F_X|, |F_Y| <= m this (about 31 deg of tilt in hover at 6 m/s^2).
    integral_band_m, integral_band_rad : the output integrals of eq. 3.50-3.51 run only while the
        position (pitch) error is inside this band (conditional integration: no windup during a
        large step of the command).
    """

    position_error_max_m: float
    horizontal_accel_max_m_s2: float
    integral_band_m: float
    integral_band_rad: float
    tilt_max_rad: float
    """largest angle of the demanded force from the vertical at low airspeed ..."""
    tilt_free_speed_m_s: tuple[float, float]
    """... relaxed linearly to 90 deg between these airspeeds (the transition corridor)."""
    biplane_brake_pitch_rad: float = 0.0
    """biplane mode: nose-up pitch added per weight of forward-force demand below the thrust floor
    (the rotors cannot push backwards: slowing down wing-borne is drag, i.e. angle of attack)."""
    biplane_brake_pitch_max_rad: float = 0.0
    """... at most this; above the quadcopter threshold a sustained braking demand ends biplane
    mode (the back-transition). 0 (the default) turns the brake off."""


@dataclass(frozen=True)
class GainSet:
    name: str
    source: str
    longitudinal: LongitudinalGains
    lateral: LateralGains
    mode_switch: ModeSwitchGains
    model: ModelEstimate
    limits: Limits


def _biplane_regressor(la: _Fields) -> str:
    key = "dyn_biplane_regressor"
    value = la.get(key) if key in la.data else "full"
    if value not in BIPLANE_REGRESSORS:
        raise la.err(key, f"expected one of {BIPLANE_REGRESSORS}, got {value!r}")
    return str(value)


BIPLANE_REGRESSORS = ("full", "bias", "off")


class _Fields:
    """Reads one TOML table, naming ``file: dotted.field`` in every error."""

    def __init__(self, data: Any, where: str, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: {where or '<root>'}: expected a table")
        self.data, self.where, self.path = data, where, path

    def _name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.path}: {self._name(key)}: {msg}")

    def get(self, key: str) -> Any:
        if key not in self.data:
            raise self.err(key, "missing")
        return self.data[key]

    def number(self, key: str, lo: float = -math.inf, hi: float = math.inf, *, strict_lo=False):
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(key, f"expected a finite number, got {v!r}")
        if v < lo or v > hi or (strict_lo and v == lo):
            bound = f"> {lo}" if strict_lo else f">= {lo}"
            raise self.err(key, f"expected {bound} and <= {hi}, got {v}")
        return float(v)

    def positive(self, key: str) -> float:
        return self.number(key, 0.0, strict_lo=True)

    def array(self, key: str, shape: tuple[int, ...], positive: bool = False) -> Mat:
        v = self.get(key)
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError) as err:
            raise self.err(key, f"expected numbers of shape {shape}, got {v!r}") from err
        if arr.shape != shape:
            raise self.err(key, f"expected shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise self.err(key, "expected finite numbers")
        if positive and not np.all(arr > 0):
            raise self.err(key, f"expected every entry > 0, got {arr.tolist()}")
        return arr

    def table(self, key: str) -> _Fields:
        return _Fields(self.get(key), self._name(key), self.path)

    def check_known(self, keys: set[str]) -> None:
        unknown = sorted(set(self.data) - keys)
        if unknown:
            raise self.err(unknown[0], f"unknown field (expected one of {', '.join(sorted(keys))})")


def _non_negative_array(f: _Fields, key: str, n: int) -> Mat:
    arr = f.array(key, (n,))
    if np.any(arr < 0):
        raise f.err(key, f"expected every entry >= 0, got {arr.tolist()}")
    return arr


def _hurwitz(f: _Fields, key: str) -> Mat:
    a = f.array(key, (2, 2))
    if not np.max(np.linalg.eigvals(a).real) < 0:
        raise f.err(key, f"expected a Hurwitz matrix, eigenvalues {np.linalg.eigvals(a).tolist()}")
    return a


def _rate_loop(f: _Fields) -> RateLoopGains:
    f.check_known({"k_p_phi", "k_d_phi", "k_p_psi", "k_d_psi", "a_dyn_ref"})
    return RateLoopGains(
        k_p_phi=f.number("k_p_phi", 0.0),
        # negative allowed: Appendix A prints K_dphi = -0.10 (the appendix-a set flies it as is)
        k_d_phi=f.number("k_d_phi", -1.0),
        k_p_psi=f.number("k_p_psi", 0.0),
        k_d_psi=f.number("k_d_psi", 0.0),
        a_dyn_ref=_hurwitz(f, "a_dyn_ref"),
    )


def parse_gain_set(data: Mapping[str, Any], path: str = "<memory>") -> GainSet:
    """Validate a decoded gain-set document."""
    root = _Fields(data, "", path)
    root.check_known(
        {
            "schema_version",
            "name",
            "description",
            "longitudinal",
            "lateral",
            "mode_switch",
            "model",
            "limits",
        }
    )
    if root.get("schema_version") != 1:
        raise root.err("schema_version", f"expected 1, got {root.get('schema_version')!r}")
    name = root.get("name")
    if not isinstance(name, str) or not name:
        raise root.err("name", "expected a non-empty string")

    lo = root.table("longitudinal")
    lo.check_known(
        {
            "split_theta_max_rad",
            "epsilon_x_n",
            "epsilon_z_n",
            "theta_max_rad",
            "k_x",
            "gamma_lqr",
            "gamma_regressor",
            "q_y_diag",
        }
    )
    longitudinal = LongitudinalGains(
        epsilon_x_n=lo.number("epsilon_x_n", 0.0),
        epsilon_z_n=lo.number("epsilon_z_n", 0.0),
        theta_max_rad=lo.number("theta_max_rad", 0.0, math.pi / 2, strict_lo=True),
        split_theta_max_rad=lo.number("split_theta_max_rad", 0.0, math.pi / 2, strict_lo=True),
        k_x=lo.array("k_x", (3, 9)),
        gamma_lqr=_non_negative_array(lo, "gamma_lqr", 3),
        gamma_regressor=_non_negative_array(lo, "gamma_regressor", 7),
        q_y_diag=lo.array("q_y_diag", (9,), positive=True),
    )

    la = root.table("lateral")
    la.check_known(
        {
            "epsilon_y_n",
            "epsilon_z_n",
            "k_p_a",
            "k_d_a",
            "k_p_kin_phi",
            "k_p_kin_psi",
            "biplane",
            "quad",
            "gamma_lat",
            "gamma_lat_bias",
            "gamma_dyn",
            "q_y_diag",
            "q_dyn_diag",
            "theta_trim_biplane_rad",
            "gamma_dyn_bias",
            "dyn_projection_nm",
            "dyn_biplane_regressor",
        }
    )
    lateral = LateralGains(
        epsilon_y_n=la.number("epsilon_y_n", 0.0),
        epsilon_z_n=la.number("epsilon_z_n", 0.0),
        k_p_a=la.positive("k_p_a"),
        k_d_a=la.positive("k_d_a"),
        k_p_kin_phi=la.positive("k_p_kin_phi"),
        k_p_kin_psi=la.positive("k_p_kin_psi"),
        biplane=_rate_loop(la.table("biplane")),
        quad=_rate_loop(la.table("quad")),
        gamma_lat=_non_negative_array(la, "gamma_lat", 3),
        gamma_lat_bias=la.number("gamma_lat_bias", 0.0),
        gamma_dyn=_non_negative_array(la, "gamma_dyn", 4),
        q_y_diag=la.array("q_y_diag", (2,), positive=True),
        q_dyn_diag=la.array("q_dyn_diag", (2,), positive=True),
        theta_trim_biplane_rad=la.number("theta_trim_biplane_rad", -1.4, 1.4),
        gamma_dyn_bias=la.number("gamma_dyn_bias", 0.0) if "gamma_dyn_bias" in la.data else 0.0,
        dyn_projection_nm=(
            la.number("dyn_projection_nm", 0.0) if "dyn_projection_nm" in la.data else 0.0
        ),
        dyn_biplane_regressor=_biplane_regressor(la),
    )

    ms = root.table("mode_switch")
    ms.check_known(
        {
            "to_biplane_below_rad",
            "to_quad_above_rad",
            "dwell_s",
            "adaptive_policy",
            "to_biplane_min_speed_m_s",
        }
    )
    to_bi = ms.number("to_biplane_below_rad", 0.0, math.pi / 2, strict_lo=True)
    to_quad = ms.number("to_quad_above_rad", 0.0, math.pi / 2, strict_lo=True)
    if not to_quad > to_bi:
        raise ms.err("to_quad_above_rad", f"expected > to_biplane_below_rad ({to_bi}) (hysteresis)")
    policy = ms.get("adaptive_policy")
    if policy not in ADAPTIVE_POLICIES:
        raise ms.err("adaptive_policy", f"expected one of {ADAPTIVE_POLICIES}, got {policy!r}")
    min_speed_key = "to_biplane_min_speed_m_s"
    mode_switch = ModeSwitchGains(
        to_bi,
        to_quad,
        ms.number("dwell_s", 0.0, 10.0),
        str(policy),
        ms.number(min_speed_key, 0.0, 100.0) if min_speed_key in ms.data else 0.0,
    )

    mo = root.table("model")
    mo.check_known(
        {"cl_alpha_per_rad", "cl_stall_rad", "cd0", "cd90", "cm0", "cm_alpha_per_rad", "lateral_cd"}
    )
    model = ModelEstimate(
        cl_alpha_per_rad=mo.number("cl_alpha_per_rad", 0.0, 10.0),
        cl_stall_rad=mo.number("cl_stall_rad", 0.0, 0.6, strict_lo=True),
        cd0=mo.number("cd0", 0.0, 2.0),
        cd90=mo.number("cd90", 0.0, 3.0),
        cm0=mo.number("cm0", -1.0, 1.0),
        cm_alpha_per_rad=mo.number("cm_alpha_per_rad", -5.0, 5.0),
        lateral_cd=_non_negative_array(mo, "lateral_cd", 3),
    )
    li = root.table("limits")
    li.check_known(
        {
            "position_error_max_m",
            "horizontal_accel_max_m_s2",
            "integral_band_m",
            "integral_band_rad",
            "tilt_max_rad",
            "tilt_free_speed_m_s",
            "biplane_brake_pitch_rad",
            "biplane_brake_pitch_max_rad",
        }
    )
    speeds = li.array("tilt_free_speed_m_s", (2,))
    if not 0 <= speeds[0] < speeds[1]:
        raise li.err("tilt_free_speed_m_s", f"expected 0 <= low < high, got {speeds.tolist()}")
    limits = Limits(
        li.positive("position_error_max_m"),
        li.positive("horizontal_accel_max_m_s2"),
        li.positive("integral_band_m"),
        li.positive("integral_band_rad"),
        li.number("tilt_max_rad", 0.0, math.pi / 2, strict_lo=True),
        (float(speeds[0]), float(speeds[1])),
        *(
            li.number(key, 0.0, math.pi / 2) if key in li.data else 0.0
            for key in ("biplane_brake_pitch_rad", "biplane_brake_pitch_max_rad")
        ),
    )
    return GainSet(name, path, longitudinal, lateral, mode_switch, model, limits)


def gain_set_names() -> list[str]:
    return sorted(p.stem for p in GAINS_DIR.glob("*.toml"))


def gain_set_path(name_or_path: str | Path) -> Path:
    """The TOML file of a gain set: a path ending in ``.toml``, else ``gains/<name>.toml``."""
    text_path = Path(name_or_path)
    return text_path if text_path.suffix == ".toml" else GAINS_DIR / f"{name_or_path}.toml"


def read_gain_set(name_or_path: str | Path = "hover") -> tuple[GainSet, bytes]:
    """The gain set by name or TOML path, and the exact bytes it was parsed from."""
    path = gain_set_path(name_or_path)
    if not path.is_file():
        raise ConfigError(
            f"gain set {str(name_or_path)!r} not found; expected a .toml file or one of "
            f"{', '.join(gain_set_names())}"
        )
    try:
        data = path.read_bytes()
        text = data.decode("utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the gain set: {err.strerror}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {err.start})") from err
    try:
        parsed = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    return parse_gain_set(parsed, str(path)), data


def load_gain_set(name_or_path: str | Path = "hover") -> GainSet:
    """Load a gain set by name (``hover``, ``forward``, ``pendulum``) or by TOML path."""
    return read_gain_set(name_or_path)[0]
