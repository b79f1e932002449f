"""The stands the flight model knows: the one list every front end offers.

``qrbp sim --stand``, ``qrbp simulate --stand``, ``sim:?stand=``, ``qrbp bench fixture --stand``
and the ground station's stand drawings all take their names from :data:`STANDS` (or
:data:`FIXTURE_STANDS`, the attitude fixtures of Ch. 4.3). What each stand constrains is in
:class:`flight.sim.Simulator`'s docstring; the compiled kernel knows a stand by its code.
"""

from __future__ import annotations

from dataclasses import dataclass

from flight.errors import ConfigError
from flight.sim import _kernel as k


@dataclass(frozen=True)
class StandParams:
    """Joint of a stand: pivot (body FRD, m), viscous (N m s/rad) and Coulomb (N m) friction.

    Decision (Ch. 4.3.3 gives no dimensions; docs/thesis-decisions.md "Pendulum stands"): the
    models are chosen to reproduce the chapter's account, that the steel stand's gains go to
    flight and the wooden stand needed about 4 times the flight gains. ``pendulum`` (steel,
    tie-rod end): pivot 0.1 m below the centre of mass in hover (along -x body), light friction;
    the hover (flight) gain set balances it. ``pendulum-wood`` (framing lumber, 3-D printed
    bushings): pivot 0.45 m below, heavy viscous friction (0.08 N m s/rad) and 0.02 N m Coulomb;
    gravity's tipping stiffness m g l (10.6 N m/rad nominal, 12.2 with the default mass error)
    then needs the flight gains x3-x4 (x1 and x2 topple onto the hard stop). Joint friction alone
    cannot make a stand need more gain: it steadies the vehicle (with 0.25 N m of Coulomb
    friction the flight gains balanced the wooden stand), so the pivot's depth carries it.
    """

    pivot_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    viscous_nms: float = 0.0
    coulomb_nm: float = 0.0


@dataclass(frozen=True)
class Stand:
    """One stand: the kernel's constraint code, its joint, and whether it is an attitude fixture
    (Ch. 4.3: the gimbal configurations and the pendulums, ``qrbp bench fixture``)."""

    kernel_code: int
    joint: StandParams
    fixture: bool


STAND_TABLE: dict[str, Stand] = {
    "free": Stand(k.STAND_FREE, StandParams(), fixture=False),
    "thrust": Stand(k.STAND_CLAMPED, StandParams(), fixture=False),
    "gimbal-long": Stand(
        k.STAND_GIMBAL_LONG, StandParams(viscous_nms=0.002, coulomb_nm=0.002), fixture=True
    ),
    "gimbal-rollyaw": Stand(
        k.STAND_GIMBAL_ROLLYAW, StandParams(viscous_nms=0.002, coulomb_nm=0.002), fixture=True
    ),
    "pendulum": Stand(
        k.STAND_PENDULUM,
        StandParams((-0.1, 0.0, 0.0), viscous_nms=0.003, coulomb_nm=0.005),
        fixture=True,
    ),
    "pendulum-wood": Stand(
        k.STAND_PENDULUM,
        StandParams((-0.45, 0.0, 0.0), viscous_nms=0.08, coulomb_nm=0.02),
        fixture=True,
    ),
}

STANDS: tuple[str, ...] = tuple(STAND_TABLE)
"""Every stand name, ``free`` (no stand: free flight) first."""

FIXTURE_STANDS: tuple[str, ...] = tuple(name for name, s in STAND_TABLE.items() if s.fixture)
"""The attitude fixtures of Ch. 4.3 (what ``qrbp bench fixture`` runs on)."""

STAND_JOINTS: dict[str, StandParams] = {name: s.joint for name, s in STAND_TABLE.items()}


def stand_code(stand: str) -> int:
    """The kernel's code of ``stand`` (raises :class:`ConfigError` for an unknown name)."""
    if stand not in STAND_TABLE:
        raise ConfigError(f"stand {stand!r}: expected one of {', '.join(STANDS)}")
    return STAND_TABLE[stand].kernel_code
