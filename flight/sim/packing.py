"""Builds the compiled kernel's arrays from :class:`VehicleParams` (the only packing code)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model.aero import AeroTable, build_table
from flight.model.frames import hover_quat
from flight.model.params import GRAVITY_M_S2, VehicleParams
from flight.model.rotor import u_full
from flight.sim import _kernel as k
from flight.sim.stands import STAND_JOINTS, stand_code

GROUND_STIFFNESS_N_M = 3000.0
GROUND_DAMPING_N_S_M = 60.0
GROUND_FRICTION = 0.6


@dataclass(frozen=True)
class Geometry:
    """Arrays shared by all vehicles of one parameter set."""

    rotor_pos: NDArray[np.float64]
    spins: NDArray[np.float64]
    strips: NDArray[np.float64]
    strip_rotor: NDArray[np.int64]
    feet: NDArray[np.float64]
    table: AeroTable

    def kernel_args(self) -> tuple:
        t = self.table
        return (
            self.rotor_pos,
            self.spins,
            self.strips,
            self.strip_rotor,
            t.cl,
            t.cd,
            float(t.alpha_rad[0]),
            t.step_rad,
        )


def build_geometry(params: VehicleParams) -> Geometry:
    w = params.wings
    n = w.strips_per_wing
    width = w.span_m / n
    radius = params.rotor_model.prop_diameter_m / 2.0
    rotor_pos = params.rotor_positions_frd_m()
    rows, owners = [], []
    for z in (-w.gap_m / 2.0, w.gap_m / 2.0):
        for j in range(n):
            y0 = -w.span_m / 2.0 + j * width
            y1 = y0 + width
            owner, frac = -1, 0.0
            for i, r in enumerate(rotor_pos):
                if np.sign(r[2]) != np.sign(z):
                    continue
                overlap = max(0.0, min(y1, r[1] + radius) - max(y0, r[1] - radius))
                if overlap / width > frac:
                    owner, frac = i, overlap / width
            rows.append([w.quarter_chord_x_m, 0.5 * (y0 + y1), z, w.area_per_wing_m2 / n, frac])
            owners.append(owner)
    x_le = w.quarter_chord_x_m + 0.25 * w.chord_m
    x_te = w.quarter_chord_x_m - 0.75 * w.chord_m
    feet = [
        [x, y, z]
        for x in (x_te, x_le)
        for y in (-w.span_m / 2, w.span_m / 2)
        for z in (-w.gap_m / 2, w.gap_m / 2)
    ]
    return Geometry(
        rotor_pos=np.ascontiguousarray(rotor_pos),
        spins=params.rotor_spins(),
        strips=np.array(rows, dtype=float),
        strip_rotor=np.array(owners, dtype=np.int64),
        feet=np.array(feet, dtype=float),
        table=build_table(params.aero, params.wings),
    )


def tail_height_m(params: VehicleParams) -> float:
    """Height of the centre of mass above the ground when standing on the trailing edges."""
    return -(params.wings.quarter_chord_x_m - 0.75 * params.wings.chord_m)


def pack_params(params: VehicleParams, stand: str) -> NDArray[np.float64]:
    """Scalar parameter vector of one vehicle on ``stand``."""
    p = np.zeros(k.NP)
    rm = params.rotor_model
    bat = params.battery
    joint = STAND_JOINTS[stand]
    p[k.P_MASS] = params.mass_kg
    p[k.P_INERTIA : k.P_INERTIA + 9] = params.inertia_kgm2.ravel()
    p[k.P_INERTIA_INV : k.P_INERTIA_INV + 9] = np.linalg.inv(params.inertia_kgm2).ravel()
    p[k.P_CT] = rm.torque_to_thrust_m
    p[k.P_TAU] = rm.time_constant_s
    p[k.P_TREF] = rm.thrust_max_n
    p[k.P_C0], p[k.P_C1], p[k.P_C2] = rm.u1_of_total_thrust_coeffs
    p[k.P_UFULL] = u_full(rm)
    p[k.P_VMAP] = rm.map_voltage_v
    p[k.P_DISK] = rm.disk_area_m2
    rho = params.aero.air_density_kg_m3
    p[k.P_POWER_K] = 1.0 / (
        rm.figure_of_merit * rm.drive_efficiency * np.sqrt(2.0 * rho * rm.disk_area_m2)
    )
    p[k.P_RHO] = params.aero.air_density_kg_m3
    p[k.P_SLIP] = params.aero.slipstream_factor
    p[k.P_CELLS] = bat.cells
    p[k.P_CAP_AH] = bat.capacity_ah
    p[k.P_RINT] = bat.internal_resistance_ohm
    p[k.P_CELL_FULL] = bat.cell_full_v
    p[k.P_CELL_EMPTY] = bat.cell_empty_v
    # ground plane at the feet of the vehicle standing at the origin (pre-compressed to rest)
    rest = params.mass_kg * GRAVITY_M_S2 / (4 * GROUND_STIFFNESS_N_M)
    p[k.P_GROUND_Z] = tail_height_m(params) - rest
    p[k.P_K_GROUND] = GROUND_STIFFNESS_N_M
    p[k.P_C_GROUND] = GROUND_DAMPING_N_S_M
    p[k.P_MU_GROUND] = GROUND_FRICTION
    p[k.P_STAND] = stand_code(stand)
    p[k.P_PIVOT : k.P_PIVOT + 3] = joint.pivot_frd_m
    p[k.P_FRIC_VISC] = joint.viscous_nms
    p[k.P_FRIC_COULOMB] = joint.coulomb_nm
    p[k.P_CHORD] = params.wings.chord_m
    p[k.P_GRAVITY] = GRAVITY_M_S2
    p[k.P_AERO] = params.aero.force_scale
    p[k.P_BODY_CDA : k.P_BODY_CDA + 3] = params.aero.body_drag_area_m2
    return p


def initial_state(params: VehicleParams, yaw_rad: float = 0.0) -> NDArray[np.float64]:
    """Standing nose up at the origin (centre of mass), at rest, rotors stopped."""
    x = np.zeros(k.NX)
    x[k.X_Q : k.X_Q + 4] = hover_quat(yaw_rad)
    x[k.X_CHARGE] = params.battery.initial_charge
    return x
