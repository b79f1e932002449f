"""Small geometry helpers for the MAVLink edge: quaternions, Euler angles, flat-earth geodesy.

Pure numpy; the quaternion algebra is :mod:`flight.model.frames`'s (the one place that maps the
thesis frames). ``q_wxyz`` rotates body FRD (= frame J, nose along the thrust) -> NED, as
``flight.types`` defines it; Euler angles are ZYX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model.frames import (
    C_P_FROM_J,
    euler_zyx_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_to_euler_zyx,
    quat_to_rotation,
    rotation_to_quat,
)
from flight.types import StateEstimate

__all__ = [
    "PX4_SITL_HOME",
    "GeoOrigin",
    "euler_to_quat",
    "quat_conjugate",
    "quat_j_to_p",
    "quat_multiply",
    "estimate_from_wire",
    "quat_p_to_j",
    "quat_to_euler",
    "quat_to_rotation",
    "rotation_to_quat",
    "to_p_frame",
]

EARTH_RADIUS_M = 6_371_000.0
"""Mean Earth radius; the flat-earth projection is exact enough over a flight field."""


def quat_to_euler(q_wxyz: NDArray[np.float64]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians, ZYX, of the body frame J (singular in hover, pitch 90 deg)."""
    return quat_to_euler_zyx(q_wxyz)


def euler_to_quat(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) of ZYX Euler angles in radians."""
    return euler_zyx_to_quat(roll, pitch, yaw)


_Q_P_FROM_J = rotation_to_quat(C_P_FROM_J.T)
"""q_P = q_J * _Q_P_FROM_J, the quaternion form of R_P = R_J C_P_FROM_J^T."""


def to_p_frame(est: StateEstimate) -> StateEstimate:
    """The estimate with attitude and rates of the Pixhawk frame P (level in hover).

    U2..U4 are moments in P and PX4's multicopter loops run in P, so the simulated autopilot's own
    controllers work on this view; telemetry keeps frame J as ``flight.types`` defines it.
    """
    w = est.omega_frd_rad_s
    return StateEstimate(
        est.t_s,
        est.pos_ned_m,
        est.vel_ned_m_s,
        quat_j_to_p(est.q_wxyz),
        np.array([w[2], w[1], -w[0]], dtype=float),  # C_P_FROM_J @ omega, spelled out (hot path)
    )


def quat_j_to_p(q_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """Attitude of frame P from the body (J) attitude."""
    return quat_multiply(np.asarray(q_wxyz, dtype=float), _Q_P_FROM_J)


def quat_p_to_j(q_p_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """Body (J) attitude from the attitude of frame P (inverse of :func:`quat_j_to_p`)."""
    return quat_multiply(np.asarray(q_p_wxyz, dtype=float), quat_conjugate(_Q_P_FROM_J))


def estimate_from_wire(
    t_s: float,
    pos_ned_m: NDArray[np.float64],
    q_p_wxyz: NDArray[np.float64],
    vel_body_p_m_s: NDArray[np.float64],
    omega_p_rad_s: NDArray[np.float64],
) -> StateEstimate:
    """The :class:`StateEstimate` (frame J) of an ODOMETRY as a Pixhawk sends it (frame P).

    The Pixhawk is mounted as a multicopter's in hover (frame P, thesis Fig. 4.3), so PX4 reports
    attitude, body velocity and rates in P; ``flight.types`` uses the body frame J. Both backends
    convert here, at the IO edge, so the simulated and the real vehicle look the same.
    """
    q_p = np.asarray(q_p_wxyz, dtype=float)
    v_ned = np.asarray(vel_body_p_m_s, dtype=float)
    if np.all(np.isfinite(q_p)):
        v_ned = quat_to_rotation(q_p) @ v_ned
    w = np.asarray(omega_p_rad_s, dtype=float)
    return StateEstimate(
        t_s,
        np.asarray(pos_ned_m, dtype=float),
        v_ned,
        quat_p_to_j(q_p),
        np.array([-w[2], w[1], w[0]]),  # C_P_FROM_J.T @ omega_P
    )


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """Home: the geodetic point that local NED (0, 0, 0) maps to."""

    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL

    def to_global(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of a local NED point (flat earth)."""
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(
            east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg)))
        )
        return lat, lon, self.alt_m - down_m

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """Local NED (north_m, east_m, down_m) of a geodetic point (inverse of to_global)."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = (
            math.radians(lon_deg - self.lon_deg)
            * EARTH_RADIUS_M
            * math.cos(math.radians(self.lat_deg))
        )
        return north, east, self.alt_m - alt_m


PX4_SITL_HOME = GeoOrigin(47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich), used when no home is given."""
