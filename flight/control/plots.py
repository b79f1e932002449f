"""Plots like the thesis's Fig. 5.1-5.4 (each controlled state, measured vs commanded), as PNG.

Left column: the longitudinal states in the order the longitudinal controller outputs them (x, z,
theta); right column: the lateral states (y, phi, psi). Measured in black, commanded in red (as
the thesis's figures). Angles: theta is the longitudinal pitch (90 deg in hover); in quadcopter
mode phi and psi are the rotations about x^J and z^J, shown as the Pixhawk-frame yaw (negated)
and roll, regular in hover (:mod:`flight.control.attitude`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from flight.atomic_write import atomic_path
from flight.errors import ConfigError
from flight.model.frames import longitudinal_pitch_rad, quat_to_p_euler


def _angles_deg(q_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.array([math.degrees(longitudinal_pitch_rad(q)) for q in q_wxyz])
    p_euler = np.array([quat_to_p_euler(q) for q in q_wxyz])
    phi = -np.degrees(p_euler[:, 2])
    psi = np.degrees(p_euler[:, 0])
    return theta, phi, psi


def plot_result(result: Any, path: str | Path, title: str | None = None) -> Path:
    """Write the Fig. 5.1-5.4-style PNG of a :class:`flight.simulate.SimResult` (atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(path)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"--plot {out}: expected a .png file name")
    t = np.asarray(result.t_s)
    pos, sp = np.asarray(result.pos_ned_m), np.asarray(result.pos_sp_ned_m)
    theta, phi, psi = _angles_deg(np.asarray(result.q_wxyz))
    att = np.asarray(result.attitude_cmd_rad)
    has_att = att.size and np.all(np.isfinite(att[:, 0]))
    cmd_theta = np.degrees(att[:, 1]) if has_att else np.full_like(t, np.nan)
    cmd_phi = np.degrees(att[:, 0]) if has_att else np.zeros_like(t)
    cmd_psi = np.degrees(att[:, 2]) if has_att else np.zeros_like(t)
    panels = [
        ("x [m]", pos[:, 0], sp[:, 0]),
        ("y [m]", pos[:, 1], sp[:, 1]),
        ("altitude -z [m]", -pos[:, 2], -sp[:, 2]),
        ("phi [deg]", phi, cmd_phi),
        ("theta [deg]", theta, cmd_theta),
        ("psi [deg]", psi, cmd_psi),
    ]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    order = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]
    for (label, meas, cmd), (r, c) in zip(panels, order):
        ax = axes[r][c]
        ax.plot(t, meas, color="black", lw=1.0, label="measured")
        if np.any(np.isfinite(cmd)):
            ax.plot(t, cmd, color="red", lw=1.0, ls="--", label="commanded")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0][0].set_title("longitudinal")
    axes[0][1].set_title("lateral")
    axes[0][0].legend(loc="best", fontsize=8)
    for c in (0, 1):
        axes[2][c].set_xlabel("t [s]")
    fig.suptitle(title or f"{result.profile} with {result.controller}: {result.status.value}")
    fig.tight_layout()
    try:
        with atomic_path(out, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)
    return out
