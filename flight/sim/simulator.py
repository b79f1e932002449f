"""Fixed-step simulator of the QRBP on its stands: one vehicle (:class:`Simulator`) or many
(:class:`BatchSimulator`).

Integration: classic RK4 at ``physics_hz`` (default 1 kHz) with the motor commands held over the
step (zero-order hold, as the ESCs see PWM). Why RK4: the stiffest modes are the rotor lag
(1 / 20 ms = 50 /s), the ground contact (~60 rad/s) and the smoothed friction (~500 /s at most);
with dt = 1 ms every |lambda dt| <= 0.5, well inside RK4's stability region (2.8), and its
4th-order accuracy keeps the energy drift of torque-free motion below 1e-9 per second (tested),
where semi-implicit Euler would need a much smaller step for the same quaternion/energy accuracy.
The quaternion is renormalized after each step. The derivative is compiled with numba.

The Pixhawk side runs when inputs arrive: :class:`flight.model.mixer.PixhawkMixer` turns U1..U4 into
the four motor commands (what ``motor_outputs()`` reports); the ESC/motor curve, the lag, the
battery sag and the aerodynamics run inside the physics step.

``estimate()`` is what PX4's estimator would publish (vehicle_odometry with motion capture):
samples every 1 / ``rate_hz`` of simulated time, each the truth ``delay_s`` earlier plus white noise;
noise sample k depends only on (seed, k), so results are identical for a seed whatever the call
pattern.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError
from flight.model.mixer import MixerOutput
from flight.model.params import VehicleParams, load_vehicle
from flight.sim import _kernel as k
from flight.sim.mixing import CompiledMixer
from flight.sim.packing import build_geometry, initial_state, pack_params
from flight.sim.stands import stand_code
from flight.types import ActuatorInputs, StateEstimate

Array = NDArray[np.float64]

PHYSICS_HZ = 1000.0
"""Default RK4 rate (why RK4 at 1 kHz: the module docstring)."""


@dataclass(frozen=True)
class EstimatorConfig:
    """PX4-like state estimate: publication rate, latency and noise (1 sigma)."""

    rate_hz: float = 250.0
    delay_s: float = 0.005
    pos_noise_m: float = 0.002
    vel_noise_m_s: float = 0.01
    att_noise_rad: float = 0.003
    rate_noise_rad_s: float = 0.01

    def noiseless(self) -> EstimatorConfig:
        return EstimatorConfig(self.rate_hz, self.delay_s, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TruthState:
    """True state of the vehicle (NED relative to the start point, body FRD)."""

    t_s: float
    pos_ned_m: Array
    vel_ned_m_s: Array
    q_wxyz: Array
    omega_frd_rad_s: Array
    rotor_thrust_n: Array
    battery_charge: float


@dataclass(frozen=True)
class LoadCells:
    """What load cells on each rotor read on the thrust stand.

    ``thrust_n``: thrust of each rotor (along +x body); ``torque_nm``: its reaction torque on the
    vehicle about z^P (= -x body, the axis of M_z^P), signed: + for rotors 1 and 2.
    """

    t_s: float
    thrust_n: Array
    torque_nm: Array


@dataclass
class _NoiseStream:
    """Deterministic noise rows by sample index, generated in blocks."""

    seed: int
    block: int = 1024
    _cache: dict[int, Array] = field(default_factory=dict)

    def row(self, index: int) -> Array:
        b = index // self.block
        if b not in self._cache:
            rng = np.random.default_rng([self.seed, b])
            self._cache = {b: rng.standard_normal((self.block, 12))}
        return self._cache[b][index % self.block]


def _scaled(params: VehicleParams, mass: float, inertia: float, aero: float) -> VehicleParams:
    if (mass, inertia, aero) == (1.0, 1.0, 1.0):
        return params
    return params.scaled(mass=mass, inertia=inertia, aero=aero)


class Simulator:
    """One QRBP on a stand.

    Parameters
    ----------
    params
        Vehicle parameters (default ``load_vehicle()``).
    stand
        - "free": free flight; the vehicle starts standing nose up on its trailing edges (ground
          contact: spring-damper with Coulomb friction at the 8 wing-tip corners);
        - "thrust": clamped on the thrust/torque stand, no motion; ``load_cells()`` reads each
          rotor's thrust and reaction torque (Ch. 4.2);
        - "gimbal-long": isolated controller stand, longitudinal configuration: fixed at the
          centre of mass, rotation about body y (pitch) only (Ch. 4.3.2, Fig. 4.6);
        - "gimbal-rollyaw": the roll-yaw configuration: rotations about body x and z only, pitch
          locked in hover (Fig. 4.7);
        - "pendulum": inverted pendulum, steel stand: a tie-rod-end pivot 0.2 m below the centre
          of mass (along -x body) is fixed, all three rotations free, light joint friction
          (Ch. 4.3.3);
        - "pendulum-wood": the first wooden pendulum: same pivot, heavy joint friction (viscous
          0.08 N m s/rad + Coulomb 0.25 N m), which is why its attitude gains had to be ~4x the
          flight gains (see ``flight.sim.stands.STAND_JOINTS``).
    seed
        Seeds the sensor noise; same seed, same result.
    physics_hz
        RK4 rate.
    mass_scale, inertia_scale, aero_scale
        Multiply the vehicle's mass, inertia and wing forces (uncertainty studies).
    estimator
        Rate, delay and noise of ``estimate()``.
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        stand: str = "free",
        seed: int = 0,
        physics_hz: float = PHYSICS_HZ,
        *,
        mass_scale: float = 1.0,
        inertia_scale: float = 1.0,
        aero_scale: float = 1.0,
        estimator: EstimatorConfig | None = None,
        yaw_rad: float = 0.0,
    ) -> None:
        stand_code(stand)
        if not (math.isfinite(physics_hz) and 50.0 <= physics_hz <= 100_000.0):
            raise ConfigError(f"physics_hz {physics_hz}: expected 50..100000 Hz")
        base = params if params is not None else load_vehicle()
        self.params = _scaled(base, mass_scale, inertia_scale, aero_scale)
        self.stand = stand
        self.seed = int(seed)
        self.physics_hz = float(physics_hz)
        self.dt_s = 1.0 / self.physics_hz
        self.estimator = estimator or EstimatorConfig()
        self._geometry = build_geometry(self.params)
        self._kargs = self._geometry.kernel_args()
        self._p = pack_params(self.params, stand)
        self.mixer = CompiledMixer(self.params, self._p)
        self._x = initial_state(self.params, yaw_rad)
        self._steps = 0
        self._commands = np.zeros(4)
        self._last_mix = self.mixer.mix(ActuatorInputs.zero())
        self._noise = _NoiseStream(self.seed)
        e = self.estimator
        self._noise_scales = np.array(
            [e.pos_noise_m, e.vel_noise_m_s, e.att_noise_rad, e.rate_noise_rad_s]
        )
        self._est_period_steps = max(1, round(self.physics_hz / self.estimator.rate_hz))
        self._delay_steps = round(self.estimator.delay_s * self.physics_hz)
        ring_len = self._delay_steps // self._est_period_steps + 4
        self._ring = np.zeros((ring_len, k.NX))
        self._ring[0] = self._x
        self._reach_m = float(np.max(np.linalg.norm(self._geometry.feet, axis=1)))

    # ---- time and stepping
    @property
    def t_s(self) -> float:
        return self._steps * self.dt_s

    def step(self, inputs: ActuatorInputs, duration_s: float) -> MixerOutput:
        """Apply ``inputs`` through the Pixhawk mixer and integrate ``duration_s`` (rounded to
        whole physics steps). Non-finite inputs stop the motors (PX4 refuses them)."""
        if duration_s < 0 or not math.isfinite(duration_s):
            raise ValueError(f"duration_s must be finite and >= 0, got {duration_s}")
        if not (
            math.isfinite(inputs.u1)
            and math.isfinite(inputs.u2)
            and math.isfinite(inputs.u3)
            and math.isfinite(inputs.u4)
        ):
            inputs = ActuatorInputs.zero()
        self._last_mix = self.mixer.mix(inputs)
        self._commands = np.ascontiguousarray(self._last_mix.commands, dtype=float)
        self.advance(round(duration_s * self.physics_hz))
        return self._last_mix

    def set_motor_commands(self, commands: Array, duration_s: float) -> None:
        """Bypass the mixer (PX4 actuator test): hold ``commands`` (4, 0..1) for ``duration_s``."""
        c = np.clip(np.asarray(commands, dtype=float), 0.0, 1.0)
        self._commands = np.ascontiguousarray(c)
        self.advance(round(duration_s * self.physics_hz))

    def advance(self, n_steps: int) -> None:
        """Integrate ``n_steps`` physics steps; the kernel snapshots the state on the estimator's
        sample grid into a ring buffer."""
        n = int(n_steps)
        if n <= 0:
            return
        k.rk4_steps_snap(  # type: ignore[call-arg]
            self._p,
            self._x,
            self._commands,
            *self._kargs,
            self._geometry.feet,
            self.dt_s,
            n,
            self._steps,
            self._est_period_steps,
            self._ring,
        )
        self._steps += n

    # ---- outputs
    def _rotation(self) -> Array:
        r = np.empty((3, 3))
        k.quat_to_rot(self._x[k.X_Q : k.X_Q + 4], r)
        return r

    def truth(self) -> TruthState:
        x = self._x
        return TruthState(
            t_s=self.t_s,
            pos_ned_m=x[k.X_POS : k.X_POS + 3].copy(),
            vel_ned_m_s=x[k.X_VEL : k.X_VEL + 3].copy(),
            q_wxyz=x[k.X_Q : k.X_Q + 4].copy(),
            omega_frd_rad_s=x[k.X_W : k.X_W + 3].copy(),
            rotor_thrust_n=self.rotor_thrust_n(),
            battery_charge=float(x[k.X_CHARGE]),
        )

    def estimate(self) -> StateEstimate:
        """Latest published estimate: truth ``delay_s`` old, sampled at ``rate_hz``, with noise."""
        period = self._est_period_steps
        index = max((self._steps - self._delay_steps) // period, 0)
        t_valid = index * period * self.dt_s
        x = self._ring[index % self._ring.shape[0]]
        out = np.empty(13)
        k.estimate_row(x, self._noise.row(index), self._noise_scales, out)  # type: ignore[call-arg]
        return StateEstimate(
            t_s=t_valid,
            pos_ned_m=out[0:3],
            vel_ned_m_s=out[3:6],
            q_wxyz=out[6:10],
            omega_frd_rad_s=out[10:13],
        )

    def motor_outputs(self) -> Array:
        """The four normalized motor commands after the Pixhawk mixer (0..1)."""
        return self._commands.copy()

    def last_mix(self) -> MixerOutput:
        return self._last_mix

    def rotor_thrust_n(self) -> Array:
        n = self._x[k.X_N : k.X_N + 4]
        return self._p[k.P_TREF] * n * n

    def load_cells(self) -> LoadCells:
        t = self.rotor_thrust_n()
        torque = self.params.rotor_spins() * self.params.rotor_model.torque_to_thrust_m * t
        return LoadCells(self.t_s, t, torque)

    def battery_v(self) -> float:
        return self.battery_v_of(self._x)

    def battery_v_of(self, state: Array) -> float:
        """Bus voltage for a raw state vector (see :meth:`state_vector`)."""
        v, _ = k.bus_state(self._p, state)
        return float(v)

    def set_state(
        self,
        pos_ned_m: Array | None = None,
        vel_ned_m_s: Array | None = None,
        q_wxyz: Array | None = None,
        omega_frd_rad_s: Array | None = None,
        rotor_thrust_n: Array | None = None,
        battery_charge: float | None = None,
    ) -> None:
        """Overwrite parts of the true state (tests, initial conditions, a fresh battery on a long
        stand session); the rest is kept."""
        x = self._x
        if pos_ned_m is not None:
            x[k.X_POS : k.X_POS + 3] = pos_ned_m
        if vel_ned_m_s is not None:
            x[k.X_VEL : k.X_VEL + 3] = vel_ned_m_s
        if q_wxyz is not None:
            q = np.asarray(q_wxyz, dtype=float)
            x[k.X_Q : k.X_Q + 4] = q / np.linalg.norm(q)
        if omega_frd_rad_s is not None:
            x[k.X_W : k.X_W + 3] = omega_frd_rad_s
        if rotor_thrust_n is not None:
            t = np.clip(np.asarray(rotor_thrust_n, dtype=float), 0.0, None)
            x[k.X_N : k.X_N + 4] = np.sqrt(t / self._p[k.P_TREF])
        if battery_charge is not None:
            if not 0.0 <= battery_charge <= 1.0:
                raise ValueError(f"battery_charge {battery_charge}: expected 0..1")
            x[k.X_CHARGE] = battery_charge
        self._ring[:] = x

    def state_vector(self) -> Array:
        """Copy of the raw kernel state (layout in ``flight.sim._kernel``; for fast recording)."""
        return self._x.copy()

    def ground_contact(self) -> bool:
        """True when any contact point touches the ground (free flight only)."""
        if self.stand != "free" or self._x[k.X_POS + 2] < self._p[k.P_GROUND_Z] - self._reach_m:
            return False
        r = self._rotation()
        z = self._x[k.X_POS + 2] + (r[2] @ self._geometry.feet.T)
        return bool(np.any(z >= self._p[k.P_GROUND_Z]))

    @property
    def ground_z_m(self) -> float:
        """NED z of the ground plane (the start point is the centre of mass at rest on it)."""
        return float(self._p[k.P_GROUND_Z])


class BatchSimulator:
    """N vehicles stepped at once (Monte Carlo). Free flight or one stand for all.

    ``mass_scale``, ``inertia_scale``, ``aero_scale`` are arrays of N factors (or scalars).
    ``step(inputs, duration_s)`` takes (N, 4) arrays of U1..U4 (or N ActuatorInputs).
    The vehicles are stepped in parallel threads (numba ``prange``); do not call ``step`` of two
    batches from two Python threads at the same time (numba's default thread pool is not
    re-entrant); one batch per process or thread at a time is fine.
    """

    def __init__(
        self,
        n: int,
        params: VehicleParams | None = None,
        stand: str = "free",
        seed: int = 0,
        physics_hz: float = PHYSICS_HZ,
        *,
        mass_scale: float | Array = 1.0,
        inertia_scale: float | Array = 1.0,
        aero_scale: float | Array = 1.0,
    ) -> None:
        if n < 1:
            raise ConfigError(f"batch size {n}: expected >= 1")
        base = params if params is not None else load_vehicle()
        ms = np.broadcast_to(np.asarray(mass_scale, dtype=float), (n,))
        js = np.broadcast_to(np.asarray(inertia_scale, dtype=float), (n,))
        as_ = np.broadcast_to(np.asarray(aero_scale, dtype=float), (n,))
        self.vehicles = [_scaled(base, ms[i], js[i], as_[i]) for i in range(n)]
        self.stand = stand
        self.seed = seed
        self.dt_s = 1.0 / physics_hz
        self.physics_hz = physics_hz
        self._geometry = build_geometry(base)
        self._kargs = self._geometry.kernel_args()
        self._p = np.stack([pack_params(v, stand) for v in self.vehicles])
        # the mixer depends on geometry and rotor maps only (shared), not on the scale factors
        self._mixers = [CompiledMixer(base, self._p[0])]
        self._x = np.stack([initial_state(v) for v in self.vehicles])
        self._u = np.zeros((n, 4))
        self._steps = 0

    @property
    def n(self) -> int:
        return self._x.shape[0]

    @property
    def t_s(self) -> float:
        return self._steps * self.dt_s

    def step(self, inputs: Array | list[ActuatorInputs], duration_s: float) -> None:
        """Mix (N, 4) inputs U1..U4 (or N ActuatorInputs) and integrate ``duration_s``."""
        if isinstance(inputs, np.ndarray):
            u = np.array(inputs, dtype=float)
        else:
            u = np.array([[i.u1, i.u2, i.u3, i.u4] for i in inputs], dtype=float)
        if u.shape != (self.n, 4):
            raise ValueError(f"expected inputs of shape ({self.n}, 4), got {u.shape}")
        u[~np.isfinite(u).all(axis=1)] = 0.0  # PX4 refuses non-finite inputs: motors stop
        m = self._mixers[0]
        k.mix_batch(self._p, m.ms, m.alloc, m.u_grids, m.m_grids, u, self._u)  # type: ignore[call-arg]
        n = round(duration_s * self.physics_hz)
        k.rk4_batch(  # type: ignore[call-arg]
            self._p, self._x, self._u, *self._kargs, self._geometry.feet, self.dt_s, n
        )
        self._steps += n

    def positions_ned_m(self) -> Array:
        return self._x[:, k.X_POS : k.X_POS + 3].copy()

    def velocities_ned_m_s(self) -> Array:
        return self._x[:, k.X_VEL : k.X_VEL + 3].copy()

    def quaternions_wxyz(self) -> Array:
        return self._x[:, k.X_Q : k.X_Q + 4].copy()

    def rates_frd_rad_s(self) -> Array:
        return self._x[:, k.X_W : k.X_W + 3].copy()
