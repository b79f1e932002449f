"""PNG plots of a stand fit: Fig. 4.5 a-d (data, fitted map, confidence band, thesis map) and a
comparison with manufacturer data like Fig. 4.1b (APC static data play the manufacturer).

Manufacturer curve (decision): APC publishes thrust against rpm, not against throttle; a motor
maker's throttle curve assumes the ideal no-load speed rpm = KV * V * u. The 7 x 4.5 in propeller
is interpolated between APC 7x4E and 7x5E (in pitch). Like the thesis's Fig. 4.1b, this ideal
curve lies far above the measured thrust, and the measured thrust is not linear in U1.
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from bench.fitting.maps import StandFit  # noqa: E402
from bench.fitting.polymap import THESIS_MAPS  # noqa: E402
from flight.atomic_write import atomic_path  # noqa: E402

TITLES = {
    "U1": "(a) T to U1 (Alg. 4.2.1, eq. 4.3)",
    "U2": "(b) M_x^P to U2 (Alg. 4.2.2, eq. 4.4)",
    "U3": "(c) M_y^P to U3 (Alg. 4.2.3, eq. 4.5)",
    "U4": "(d) M_z^P to U4 (Alg. 4.2.4, eq. 4.6)",
}
XLABEL = {"U1": "T (N)", "U2": "M_x^P (N m)", "U3": "M_y^P (N m)", "U4": "M_z^P (N m)"}


def plot_maps(fit: StandFit, path: Path, title: str = "") -> Path:
    """Fig. 4.5 a-d as one PNG: measured points (up / down sweeps), fitted inverse map with its
    95 % confidence band, and the thesis's map on its stated range."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    for ax, name in zip(axes.ravel(), ("U1", "U2", "U3", "U4")):
        ax.set_title(TITLES[name], fontsize=10)
        ax.set_xlabel(XLABEL[name])
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        if name not in fit.data:
            ax.text(0.5, 0.5, "not measured", ha="center", transform=ax.transAxes)
            continue
        d, m = fit.data[name], fit.inverse[name]
        dirs = np.array(d.direction)
        for direction, marker in (("up", "^"), ("down", "v")):
            sel = dirs == direction
            if sel.any():
                ax.plot(
                    d.quantity[sel], d.u[sel], marker, ms=4, ls="", label=f"measured ({direction})"
                )
        lo, hi = m.valid_range
        x = np.linspace(lo, hi, 200)
        band = m.band_halfwidth(x)
        ax.plot(x, m(x), "C3", label=f"fit (RMS {m.residual_rms:.4f}, R^2 {m.r2:.4f})")
        ax.fill_between(x, m(x) - band, m(x) + band, color="C3", alpha=0.2, label="95 % band")
        t = THESIS_MAPS[name]
        xt = np.linspace(*t.valid_range, 200)
        ax.plot(xt, t(xt), "k--", lw=1, label="thesis")
        mlo, mhi = m.monotonic_range
        ax.axvspan(mlo, mhi, color="C2", alpha=0.05)
        ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_path(path, suffix=path.suffix) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def _read_apc(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    rpm = np.array([float(r["rpm"]) for r in rows])
    thrust = np.array([float(r["thrust_n"]) for r in rows])
    return rpm, thrust


def manufacturer_thrust_n(
    u1: NDArray[np.float64], props_dir: Path, kv_rpm_per_v: float, voltage_v: float
) -> NDArray[np.float64]:
    """Ideal throttle curve of one rotor: APC thrust at rpm = KV * V * u, 7x4.5 interpolated."""
    rpm4, t4 = _read_apc(Path(props_dir) / "apc_7x4E_static_pythrust.csv")
    rpm5, t5 = _read_apc(Path(props_dir) / "apc_7x5E_static_pythrust.csv")
    rpm = kv_rpm_per_v * voltage_v * np.asarray(u1, dtype=float)
    return 0.5 * (np.interp(rpm, rpm4, t4) + np.interp(rpm, rpm5, t5))


def plot_manufacturer(
    fit: StandFit,
    props_dir: Path,
    path: Path,
    rotors: int = 4,
    kv_rpm_per_v: float = 1200.0,
    voltage_v: float = 22.2,
) -> Path:
    """Like Fig. 4.1b: measured thrust per rotor against U1 next to the manufacturer's curve."""
    fig, ax = plt.subplots(figsize=(7, 5))
    u = np.linspace(0.0, 1.0, 101)
    ax.plot(
        u,
        manufacturer_thrust_n(u, props_dir, kv_rpm_per_v, voltage_v),
        "k--",
        label=f"manufacturer (APC 7x4.5, ideal {kv_rpm_per_v:g} KV x {voltage_v:g} V)",
    )
    if "U1" in fit.data:
        d = fit.data["U1"]
        ax.plot(d.u, d.quantity / rotors, "o", ms=4, label="measured (per rotor)")
        f = fit.forward["U1"]
        ax.plot(u[u >= d.u.min()], f(u[u >= d.u.min()]) / rotors, "C3", label="fitted T(U1) / 4")
    ax.set_xlabel("U1")
    ax.set_ylabel("thrust per rotor (N)")
    ax.set_title("Measured thrust vs manufacturer data (like Fig. 4.1b)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_path(path, suffix=path.suffix) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path
