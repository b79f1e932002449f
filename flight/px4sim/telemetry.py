"""Telemetry messages of the simulated vehicle, built from one snapshot of its state.

Which MAVSDK field each message feeds is listed in ``docs/facts.md``: position <-
GLOBAL_POSITION_INT, attitude <- ATTITUDE(_QUATERNION), battery <- BATTERY_STATUS, health <-
SYS_STATUS (``is_armable`` <- PREARM bit 28), landed state <- EXTENDED_SYS_STATE, odometry / IMU /
actuator outputs <- ODOMETRY / HIGHRES_IMU / ACTUATOR_OUTPUT_STATUS. All timestamps are the
simulated clock (``time_boot_ms`` / ``time_usec`` since the simulated boot).

Frames (documented decision): attitude, body velocity, rates and IMU are those of the Pixhawk's
frame P, as a real PX4 mounted per thesis Fig. 4.3 reports them (level in hover, so ATTITUDE's
Euler angles are regular and a ground station shows a hovering vehicle level). The client
backends turn them into frame J (:func:`flight.link.geo.estimate_from_wire`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink2

from flight.link.dialect import MAVLink_esc_status_message
from flight.link.geo import GeoOrigin, quat_to_euler, quat_to_rotation
from flight.link.px4 import SYS_STATUS_PREARM_CHECK
from flight.types import StateEstimate

UINT16_MAX = 65535
NAN = float("nan")

SENSORS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink2.MAV_SYS_STATUS_AHRS
    | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
)
MAX_RPM = 25_000.0
"""ESC_STATUS rpm at motor output 1 (a 7 in prop on the thesis's motors; informational)."""


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What the telemetry of one instant is made of."""

    t_s: float
    est: StateEstimate  # in frame P (see the module docstring)
    accel_frd_m_s2: NDArray[np.float64]  # specific force in frame P (what the IMU reads)
    motor_outputs: NDArray[np.float64]  # 0..1 after the mixer
    battery_v: float
    battery_remaining: float  # 0..1
    prearm_ok: bool
    landed_state: int  # MAV_LANDED_STATE_*
    home: GeoOrigin
    n_cells: int

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.t_s * 1000)) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(round(self.t_s * 1e6))


def _finite(x: float, default: float = 0.0) -> float:
    return float(x) if math.isfinite(x) else default


def attitude(s: Snapshot) -> Any:
    roll, pitch, yaw = quat_to_euler(s.est.q_wxyz)
    w = s.est.omega_frd_rad_s
    return mavlink2.MAVLink_attitude_message(s.time_boot_ms, roll, pitch, yaw, w[0], w[1], w[2])


def attitude_quaternion(s: Snapshot) -> Any:
    q, w = s.est.q_wxyz, s.est.omega_frd_rad_s
    return mavlink2.MAVLink_attitude_quaternion_message(
        s.time_boot_ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2]
    )


def local_position_ned(s: Snapshot) -> Any:
    p, v = s.est.pos_ned_m, s.est.vel_ned_m_s
    return mavlink2.MAVLink_local_position_ned_message(
        s.time_boot_ms, p[0], p[1], p[2], v[0], v[1], v[2]
    )


def global_position_int(s: Snapshot) -> Any:
    p, v = s.est.pos_ned_m, s.est.vel_ned_m_s
    lat, lon, alt = s.home.to_global(float(p[0]), float(p[1]), float(p[2]))
    _, _, yaw = quat_to_euler(s.est.q_wxyz)
    hdg = int(round(math.degrees(yaw) % 360 * 100)) % 36000

    def cm_s(x: float) -> int:
        return int(max(-32767, min(32767, round(x * 100))))

    return mavlink2.MAVLink_global_position_int_message(
        s.time_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        int(round(-p[2] * 1000)), cm_s(v[0]), cm_s(v[1]), cm_s(v[2]), hdg,
    )  # fmt: skip


def odometry(s: Snapshot) -> Any:
    """Pose in LOCAL_NED, velocity in BODY_FRD (child frame), as PX4 sends it."""
    p, q, w = s.est.pos_ned_m, s.est.q_wxyz, s.est.omega_frd_rad_s
    v_body = quat_to_rotation(q).T @ np.asarray(s.est.vel_ned_m_s)
    cov = [NAN] * 21
    cov[0] = 0.0  # first entry not NaN: covariances unknown but the pose is valid
    return mavlink2.MAVLink_odometry_message(
        s.time_usec, mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD,
        p[0], p[1], p[2], [q[0], q[1], q[2], q[3]], v_body[0], v_body[1], v_body[2],
        w[0], w[1], w[2], cov, cov, 0, mavlink2.MAV_ESTIMATOR_TYPE_NAIVE, 100,
    )  # fmt: skip


def highres_imu(s: Snapshot) -> Any:
    a, w = s.accel_frd_m_s2, s.est.omega_frd_rad_s
    mag_frd = quat_to_rotation(s.est.q_wxyz).T @ np.array([0.21, 0.02, 0.43])  # gauss, Zurich-ish
    alt = s.home.alt_m - float(s.est.pos_ned_m[2])
    pressure_hpa = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
    return mavlink2.MAVLink_highres_imu_message(
        s.time_usec, a[0], a[1], a[2], w[0], w[1], w[2], mag_frd[0], mag_frd[1], mag_frd[2],
        pressure_hpa, 0.0, alt, 25.0, 0x1FFF, 0,
    )  # fmt: skip


def sys_status(s: Snapshot) -> Any:
    health = SENSORS | (SYS_STATUS_PREARM_CHECK if s.prearm_ok else 0)
    present = SENSORS | SYS_STATUS_PREARM_CHECK
    return mavlink2.MAVLink_sys_status_message(
        present, present, health, 200, int(min(s.battery_v * 1000, UINT16_MAX - 1)), -1,
        int(round(s.battery_remaining * 100)), 0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def battery_status(s: Snapshot) -> Any:
    """Cell voltages (all cells equal): MAVSDK sums the valid entries to the pack voltage."""
    cell_mv = int(round(s.battery_v / max(s.n_cells, 1) * 1000))
    voltages = [cell_mv] * s.n_cells + [UINT16_MAX] * (10 - s.n_cells)
    return mavlink2.MAVLink_battery_status_message(
        0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, 2500, voltages[:10],
        -1, -1, -1, int(round(s.battery_remaining * 100)),
    )  # fmt: skip


def extended_sys_state(s: Snapshot) -> Any:
    return mavlink2.MAVLink_extended_sys_state_message(mavlink2.MAV_VTOL_STATE_MC, s.landed_state)


def actuator_output_status(s: Snapshot) -> Any:
    n = len(s.motor_outputs)
    values = [float(x) for x in s.motor_outputs] + [0.0] * (32 - n)
    return mavlink2.MAVLink_actuator_output_status_message(s.time_usec, (1 << n) - 1, values)


def esc_status(s: Snapshot) -> Any:
    outputs = [_finite(float(x)) for x in s.motor_outputs[:4]]
    outputs += [0.0] * (4 - len(outputs))
    rpm = [int(o * MAX_RPM) for o in outputs]
    return MAVLink_esc_status_message(
        0, s.time_usec, rpm, [s.battery_v] * 4, [o * 20.0 for o in outputs]
    )


def home_position(s: Snapshot) -> Any:
    h = s.home
    return mavlink2.MAVLink_home_position_message(
        int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(round(h.alt_m * 1000)),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, s.time_usec,
    )  # fmt: skip


BUILDERS: dict[int, Callable[[Snapshot], Any]] = {
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink2.MAVLINK_MSG_ID_ODOMETRY: odometry,
    mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    MAVLink_esc_status_message.id: esc_status,
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: home_position,
}
"""Message id -> builder, for streams and MAV_CMD_REQUEST_MESSAGE."""

STATE_STREAMS_HZ: dict[int, float] = {
    mavlink2.MAVLINK_MSG_ID_ODOMETRY: 100.0,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 50.0,
    MAVLink_esc_status_message.id: 10.0,
}
"""Default rates of the streams scheduled on simulated time (what a controller reads)."""

STATUS_STREAMS_HZ: dict[int, float] = {
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
}
"""Default rates of the status streams scheduled on the wall clock (heartbeat is separate)."""
