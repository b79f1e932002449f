"""How the simulated vehicle differs from the controller's model (uncertainty studies).

:class:`ModelError` is one value object for every error the simulator can put between the
controller's model and the flying vehicle:

- ``mass_scale``, ``inertia_scale``, ``aero_scale``: true / modelled mass, inertia, wing forces;
- ``rotor_efficiency``: per-rotor thrust factor (rotor i gives ``eff_i`` times the thrust the
  Pixhawk's maps predict for its command: a damaged propeller, a weak motor or ESC);
- ``cg_offset_frd_m``: the true centre of mass lies this far (body FRD) from the nominal one;
  the rotors, wings and contact points act about the true one while the Pixhawk's allocation
  stays the nominal airframe's (configured once, as on the real vehicle), so the offset reaches
  the controller as an unmodelled moment instead of cancelling itself;
- ``payload_kg`` / ``payload_drop_s``: a payload carried at the centre of mass and released at
  ``payload_drop_s`` (the mass steps down);
- ``wind_ned_m_s``: steady wind; ``gust_m_s`` / ``gust_start_s``: a discrete "1 - cos" gust of
  peak ``gust_m_s`` and length :data:`GUST_LENGTH_S`, along the steady wind's direction, or
  north when there is no steady wind.

The time-varying parts (payload release, gust) are applied by :meth:`ModelError.at` once per
controller tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from flight.errors import ConfigError

GUST_LENGTH_S = 2.0
"""Duration of the discrete gust (the "1 - cos" shape of MIL-F-8785C, on time)."""


@dataclass(frozen=True)
class ModelError:
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    aero_scale: float = 1.0
    rotor_efficiency: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    cg_offset_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_kg: float = 0.0
    payload_drop_s: float = math.inf
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_m_s: float = 0.0
    gust_start_s: float = math.inf

    def __post_init__(self) -> None:
        for name in ("mass_scale", "inertia_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} {v}: expected a positive number")
        if not (math.isfinite(self.aero_scale) and self.aero_scale >= 0):
            raise ConfigError(f"aero_scale {self.aero_scale}: expected a number >= 0")
        if len(self.rotor_efficiency) != 4 or not all(
            math.isfinite(e) and 0.0 < e <= 1.5 for e in self.rotor_efficiency
        ):
            raise ConfigError(
                f"rotor efficiency {self.rotor_efficiency}: expected 4 factors in (0, 1.5]"
            )
        if len(self.cg_offset_frd_m) != 3 or not all(
            math.isfinite(c) and abs(c) <= 0.1 for c in self.cg_offset_frd_m
        ):
            raise ConfigError(
                f"cg offset {self.cg_offset_frd_m} m: expected 3 finite offsets of at most 0.1 m"
            )
        if not (math.isfinite(self.payload_kg) and self.payload_kg >= 0):
            raise ConfigError(f"payload {self.payload_kg} kg: expected a mass >= 0")
        if len(self.wind_ned_m_s) != 3 or not all(
            math.isfinite(w) and abs(w) <= 30 for w in self.wind_ned_m_s
        ):
            raise ConfigError(f"wind {self.wind_ned_m_s} m/s: expected 3 components of <= 30 m/s")
        if not (math.isfinite(self.gust_m_s) and abs(self.gust_m_s) <= 30):
            raise ConfigError(f"gust {self.gust_m_s} m/s: expected at most 30 m/s")

    @property
    def is_time_varying(self) -> bool:
        return self.payload_kg > 0 or self.gust_m_s != 0.0

    def mass_extra_kg(self, t_s: float) -> float:
        """Payload mass still on board at ``t_s``."""
        return self.payload_kg if t_s < self.payload_drop_s else 0.0

    def wind_at(self, t_s: float) -> tuple[float, float, float]:
        """Wind NED (m/s) at ``t_s``: steady wind plus the gust."""
        w = self.wind_ned_m_s
        tau = t_s - self.gust_start_s
        if self.gust_m_s == 0.0 or not 0.0 <= tau <= GUST_LENGTH_S:
            return w
        size = 0.5 * self.gust_m_s * (1.0 - math.cos(2.0 * math.pi * tau / GUST_LENGTH_S))
        norm = math.sqrt(sum(c * c for c in w))
        d = tuple(c / norm for c in w) if norm > 1e-9 else (1.0, 0.0, 0.0)
        return (w[0] + size * d[0], w[1] + size * d[1], w[2] + size * d[2])

    def as_dict(self) -> dict[str, object]:
        """JSON-able description (only what differs from the nominal vehicle, plus the 3 scales)."""
        out: dict[str, object] = {
            "mass_scale": self.mass_scale,
            "inertia_scale": self.inertia_scale,
            "aero_scale": self.aero_scale,
        }
        if self.rotor_efficiency != (1.0, 1.0, 1.0, 1.0):
            out["rotor_efficiency"] = list(self.rotor_efficiency)
        if any(self.cg_offset_frd_m):
            out["cg_offset_m"] = list(self.cg_offset_frd_m)
        if self.payload_kg > 0:
            out["payload_drop"] = {"kg": self.payload_kg, "t_s": self.payload_drop_s}
        if any(self.wind_ned_m_s):
            out["wind_m_s"] = list(self.wind_ned_m_s)
        if self.gust_m_s:
            out["gust"] = {"m_s": self.gust_m_s, "t_s": self.gust_start_s}
        return out


NOMINAL_VEHICLE = ModelError()


def rotor_efficiency(pairs: list[tuple[int, float]]) -> tuple[float, float, float, float]:
    """Four factors from (rotor number 1-4, factor) pairs; rotors not named stay at 1."""
    eff = [1.0, 1.0, 1.0, 1.0]
    for index, factor in pairs:
        if not 1 <= index <= 4:
            raise ConfigError(f"rotor efficiency: rotor {index}: expected a rotor number 1-4")
        eff[index - 1] = factor
    return (eff[0], eff[1], eff[2], eff[3])


def parse_triple(option: str, text: str) -> tuple[float, float, float]:
    """``"X,Y,Z"`` -> three floats (one-line error naming ``option`` otherwise)."""
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{option} {text!r}: expected three numbers X,Y,Z")
    return (vals[0], vals[1], vals[2])


def parse_at(option: str, text: str) -> tuple[float, float]:
    """``"A@T"`` -> (A, T) with T >= 0 seconds."""
    value, sep, when = text.partition("@")
    try:
        a, t = float(value), float(when)
    except ValueError:
        sep = ""
    if not sep or not (math.isfinite(a) and math.isfinite(t) and t >= 0):
        raise ConfigError(f"{option} {text!r}: expected VALUE@SECONDS, e.g. 0.3@7")
    return a, t


def parse_rotor_factor(option: str, text: str) -> tuple[int, float]:
    """``"I=F"`` -> (rotor number, factor)."""
    index, sep, factor = text.partition("=")
    try:
        i, f = int(index), float(factor)
    except ValueError:
        sep = ""
    if not sep or not 1 <= i <= 4 or not (math.isfinite(f) and f >= 0):
        raise ConfigError(
            f"{option} {text!r}: expected ROTOR=FACTOR, rotor 1-4 and a finite factor >= 0, "
            "e.g. 1=0.7"
        )
    return i, f


def with_options(
    base: ModelError,
    *,
    mass_scale: float | None = None,
    inertia_scale: float | None = None,
    aero_scale: float | None = None,
    rotor_factors: list[tuple[int, float]] | None = None,
    cg_offset_frd_m: tuple[float, float, float] | None = None,
    payload_drop: tuple[float, float] | None = None,
    wind_ned_m_s: tuple[float, float, float] | None = None,
    gust: tuple[float, float] | None = None,
) -> ModelError:
    """``base`` with every option that was given (not None) replacing its field."""
    changes: dict[str, object] = {}
    for key, value in (
        ("mass_scale", mass_scale),
        ("inertia_scale", inertia_scale),
        ("aero_scale", aero_scale),
        ("cg_offset_frd_m", cg_offset_frd_m),
        ("wind_ned_m_s", wind_ned_m_s),
    ):
        if value is not None:
            changes[key] = value
    if rotor_factors:
        changes["rotor_efficiency"] = rotor_efficiency(rotor_factors)
    if payload_drop is not None:
        changes["payload_kg"], changes["payload_drop_s"] = payload_drop
    if gust is not None:
        changes["gust_m_s"], changes["gust_start_s"] = gust
    return replace(base, **changes)  # type: ignore[arg-type]
