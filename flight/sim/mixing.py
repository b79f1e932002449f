"""The compiled Pixhawk mixer of the simulator (same chain as :class:`PixhawkMixer`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flight.model.mixer import YAW_THRUST_BOOST, MixerOutput, PixhawkMixer
from flight.model.params import VehicleParams
from flight.sim import _kernel as k
from flight.types import ActuatorInputs


class CompiledMixer:
    """``mix(inputs) -> MixerOutput`` with the numba kernel; the numpy ``PixhawkMixer`` is its
    reference (tests compare them)."""

    def __init__(self, params: VehicleParams, packed: NDArray[np.float64]) -> None:
        self.reference = PixhawkMixer(params)
        ref = self.reference
        self._p = packed
        self.ms = np.zeros(k.NM)
        self.ms[k.M_LINEAR] = 1.0 if ref.channels[0].linear else 0.0
        self.ms[k.M_SLOPE : k.M_SLOPE + 3] = [c.slope for c in ref.channels]
        self.ms[k.M_TMAX] = ref.t_max
        self.ms[k.M_BOOST] = YAW_THRUST_BOOST
        self.alloc = np.ascontiguousarray(ref.a)
        self.u_grids = np.ascontiguousarray(np.stack([c.u_grid for c in ref.channels]))
        self.m_grids = np.ascontiguousarray(np.stack([c.m_grid for c in ref.channels]))
        self._u = np.zeros(4)
        self._flags = np.zeros(2)

    def mix(self, inputs: ActuatorInputs) -> MixerOutput:
        u = self._u
        u[0], u[1], u[2], u[3] = inputs.u1, inputs.u2, inputs.u3, inputs.u4
        commands = np.empty(4)
        thrust = np.empty(4)
        k.mix(
            self._p,
            self.ms,
            self.alloc,
            self.u_grids,
            self.m_grids,
            u,
            commands,
            thrust,
            self._flags,
        )
        sat = []
        if not 0.0 <= inputs.u1 <= 1.0:
            sat.append("u1")
        for name, v in (("u2", inputs.u2), ("u3", inputs.u3), ("u4", inputs.u4)):
            if not -0.5 <= v <= 0.5:
                sat.append(name)
        if self._flags[0]:
            sat.append("roll_pitch")
        if self._flags[1]:
            sat.append("yaw")
        return MixerOutput(commands, thrust, self.reference.b @ thrust, tuple(sat))
