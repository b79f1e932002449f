"""The one factory of the flight model that every front end uses: :func:`make_simulator`.

``qrbp sim`` and ``sim:`` URLs (:mod:`flight.px4sim.url`), ``qrbp simulate``
(:mod:`flight.simulate`), the bench's simulated stand (:mod:`bench.sim_env`) and the simulated
attitude fixtures (:mod:`bench.fixtures.sim_setup`) build their simulator here. They differ only
in arguments they pass on purpose: the bench powers the clamped vehicle from its rig's bench
supply (``supply``) and steps it at 200 Hz (it has no dynamics faster than the 20 ms rotor lag, and
200 Hz divides the bench runner's ticks); ``qrbp simulate`` scales the vehicle against the
controller's model for uncertainty studies.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from flight.model.params import VehicleParams, load_vehicle
from flight.sim.simulator import PHYSICS_HZ, EstimatorConfig, Simulator


@dataclass(frozen=True)
class BenchSupply:
    """A laboratory supply of ``volts`` behind ``resistance_ohm`` powering the vehicle on a stand
    instead of its battery."""

    volts: float
    resistance_ohm: float


def powered_by_supply(params: VehicleParams, supply: BenchSupply) -> VehicleParams:
    """``params`` with the battery replaced by ``supply``: a battery that does not run down, whose
    cells sit at the supply's voltage, with the supply's resistance as its internal resistance."""
    bat = params.battery
    cell_v = supply.volts / bat.cells
    as_battery = replace(
        bat,
        capacity_ah=1.0e4,  # a supply does not run down
        internal_resistance_ohm=supply.resistance_ohm,
        cell_full_v=cell_v + 1e-6,
        cell_empty_v=cell_v - 1e-6,
    )
    return replace(params, battery=as_battery)


def make_simulator(
    stand: str = "free",
    seed: int = 0,
    *,
    params: VehicleParams | None = None,
    supply: BenchSupply | None = None,
    physics_hz: float = PHYSICS_HZ,
    mass_scale: float = 1.0,
    inertia_scale: float = 1.0,
    aero_scale: float = 1.0,
    estimator: EstimatorConfig | None = None,
) -> Simulator:
    """The flight model on ``stand`` (one of :data:`flight.sim.stands.STANDS`).

    ``params``: the vehicle (default ``load_vehicle()``); ``supply``: power it from a bench supply
    instead of its battery; the scales multiply the vehicle's mass, inertia and wing forces.
    Raises :class:`flight.errors.ConfigError` for an unknown stand or a bad physics rate.
    """
    vehicle = params if params is not None else load_vehicle()
    if supply is not None:
        vehicle = powered_by_supply(vehicle, supply)
    return Simulator(
        vehicle,
        stand=stand,
        seed=seed,
        physics_hz=physics_hz,
        mass_scale=mass_scale,
        inertia_scale=inertia_scale,
        aero_scale=aero_scale,
        estimator=estimator,
    )
