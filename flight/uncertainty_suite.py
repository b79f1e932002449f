"""Named model-error scenarios and the uncertainty suite (baseline against MRAC).

:data:`SCENARIOS` are the cases the adaptive controllers exist for. Each one starts from the
default model error of ``qrbp simulate`` (mass x1.15, inertia x1.3, wing forces x0.8) and adds
one error: one rotor at 70-85 % efficiency, a 3 cm centre-of-gravity offset along each body axis,
60 % more mass, twice the inertia, a payload release, steady wind and a gust. The ``target``
flag marks the cases the adaptive controller's acceptance is judged on (rotor efficiency, CG
offset, mass, inertia); the others are reported for information.

:func:`run_suite` flies every scenario with each controller on the same seed, on the study
executor (:mod:`flight.study.executor`: local processes or a Dask cluster, journal, resume);
:func:`table` formats the rows; :func:`plot_suite` writes the figure (worst-axis RMS per case and controller,
and the adaptive-gain norms over time for the rotor-fault case).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from flight.atomic_write import atomic_path
from flight.errors import ConfigError
from flight.sim.model_error import ModelError
from flight.simulate import SimResult, SimStatus, run_simulation
from flight.study.executor import StudyOptions, run_study
from flight.study.journal import open_study_journal

DEFAULT_ERROR = ModelError(mass_scale=1.15, inertia_scale=1.3, aero_scale=0.8)
"""The default model error of ``qrbp simulate`` (the real vehicle's, see flight.control.studies)."""


@dataclass(frozen=True)
class Scenario:
    name: str
    error: ModelError
    description: str
    target: bool = True


def _case(name: str, description: str, target: bool = True, **changes: Any) -> Scenario:
    return Scenario(name, replace(DEFAULT_ERROR, **changes), description, target)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        _case("nominal", "default model error only", target=False),
        _case("rotor1-70", "rotor 1 at 70 % thrust", rotor_efficiency=(0.70, 1.0, 1.0, 1.0)),
        _case("rotor1-75", "rotor 1 at 75 % thrust", rotor_efficiency=(0.75, 1.0, 1.0, 1.0)),
        _case("rotor1-80", "rotor 1 at 80 % thrust", rotor_efficiency=(0.80, 1.0, 1.0, 1.0)),
        _case("rotor1-85", "rotor 1 at 85 % thrust", rotor_efficiency=(0.85, 1.0, 1.0, 1.0)),
        _case("cg-x-3cm", "CG 3 cm along body x (thrust axis)", cg_offset_frd_m=(0.03, 0, 0)),
        _case("cg-y-2cm", "CG 2 cm along body y (span)", cg_offset_frd_m=(0, 0.02, 0)),
        _case("cg-y-3cm", "CG 3 cm along body y (span)", cg_offset_frd_m=(0, 0.03, 0)),
        _case("cg-z-3cm", "CG 3 cm along body z (wing normal)", cg_offset_frd_m=(0, 0, 0.03)),
        _case("mass-160", "mass x1.6", mass_scale=1.6),
        _case("inertia-200", "inertia x2", inertia_scale=2.0),
        _case(
            "payload-drop",
            "0.4 kg payload released at 7 s",
            target=False,
            payload_kg=0.4,
            payload_drop_s=7.0,
        ),
        _case("wind-3", "steady 3 m/s wind from the south", target=False, wind_ned_m_s=(3, 0, 0)),
        _case("gust-4", "4 m/s gust at 6 s", target=False, gust_m_s=4.0, gust_start_s=6.0),
    )
}

SUITES: dict[str, tuple[str, ...]] = {"uncertainty": tuple(SCENARIOS)}


def scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise ConfigError(f"--scenario {name!r}: expected one of {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def suite_names(name: str) -> tuple[str, ...]:
    if name not in SUITES:
        raise ConfigError(f"--suite {name!r}: expected one of {', '.join(SUITES)}")
    return SUITES[name]


def worst_axis_rms_m(result: SimResult) -> float:
    return max(result.rms_m().values())


def row(case: Scenario, result: SimResult) -> dict[str, Any]:
    """One line of the suite's table (JSON-able)."""
    rms = result.rms_m()
    return {
        "scenario": case.name,
        "target": case.target,
        "controller": result.controller,
        "status": result.status.value,
        "crashed": result.status is not SimStatus.COMPLETED,
        "rms_m": {k: round(v, 5) for k, v in rms.items()},
        "worst_rms_m": round(max(rms.values()), 5),
        "max_error_m": round(result.max_error_m(), 4),
    }


@dataclass(frozen=True)
class SuiteRun:
    """What every case of a suite shares (pickled to the workers with each chunk)."""

    profile: str = "hover"
    seed: int = 0
    sim_options: dict[str, Any] = field(default_factory=dict)


def fault_case(names: Sequence[str]) -> str:
    """The case whose time history the figure shows: the first rotor fault (else the first)."""
    return next((n for n in names if n.startswith("rotor")), names[0])


def fly_case(run: SuiteRun, case: tuple[str, str, bool]) -> dict[str, Any]:
    """One (scenario, controller) of the suite: its row and, when ``trace``, the time history
    the figure draws (:func:`trace`)."""
    name, ctrl, with_trace = case
    result = run_simulation(
        run.profile, ctrl, seed=run.seed, model_error=scenario(name).error, **run.sim_options
    )
    out: dict[str, Any] = {"row": row(scenario(name), result)}
    if with_trace:
        out["trace"] = trace(result)
    return out


def trace(result: SimResult) -> dict[str, list[float]]:
    """The time history of the figure: time, |position error| and the adaptive-gain norms."""
    import numpy as np

    err = np.linalg.norm(result.pos_ned_m - result.pos_sp_ned_m, axis=1)
    out = {"t_s": [float(t) for t in result.t_s], "error_m": [float(e) for e in err]}
    for key in ("k_long_norm", "k_lat_norm", "k_dyn_norm"):
        values = result.diagnostics.get(key)
        if values is not None and np.nanmax(np.abs(values)) > 0:
            out[key] = [float(v) for v in values]
    return out


def run_suite(
    names: Sequence[str],
    controllers: Sequence[str] = ("baseline", "mrac"),
    profile: str = "hover",
    seed: int = 0,
    options: StudyOptions = StudyOptions(workers=1),  # noqa: B008 (frozen)
    journal: bool = False,
    **sim_options: Any,
) -> tuple[list[dict[str, Any]], dict[tuple[str, str], dict[str, list[float]]]]:
    """Fly every scenario with every controller (same seed), on the study executor; the rows,
    and the traces of the figure's case by (scenario, controller). ``journal`` (or
    ``options.resume`` / ``options.journal``) journals the cases as they finish."""
    for name in names:
        scenario(name)
    shown = fault_case(names)
    cases = [(n, c, n == shown) for n in names for c in controllers]
    book = None
    if journal or options.resume or options.journal is not None:
        header = {
            "kind": "uncertainty-suite",
            "cases": [[n, c] for n, c, _ in cases],
            "profile": profile,
            "seed": seed,
            "sim_options": {k: v for k, v in sorted(sim_options.items())},
        }
        book = open_study_journal(options.journal, header, options.resume)
    try:
        out = run_study(
            functools.partial(fly_case, SuiteRun(profile, seed, dict(sim_options))),
            cases,
            options,
            journal=book,
            describe=lambda _i, case: {"scenario": case[0], "controller": case[1]},
            label="uncertainty suite",
        )
        if book is not None:
            book.finish()
    finally:
        if book is not None:
            book.close()
    rows = [o["row"] for o in out]
    traces = {(n, c): o["trace"] for (n, c, _), o in zip(cases, out) if "trace" in o}
    return rows, traces


def compare(rows: list[dict[str, Any]], a: str = "baseline", b: str = "mrac") -> dict[str, Any]:
    """Targets of the adaptive controller over the ``target`` cases: mean reduction of the
    worst-axis RMS of ``b`` against ``a``, the worst relative change, crashes of ``b`` where
    ``a`` survived."""
    by = {(r["scenario"], r["controller"]): r for r in rows}
    changes, new_crashes = [], []
    for r in rows:
        if r["controller"] != a or not r["target"] or (r["scenario"], b) not in by:
            continue
        other = by[(r["scenario"], b)]
        if other["crashed"] and not r["crashed"]:
            new_crashes.append(r["scenario"])
        if not r["crashed"] and not other["crashed"]:
            changes.append(other["worst_rms_m"] / r["worst_rms_m"] - 1.0)
    return {
        "mean_change": round(sum(changes) / len(changes), 4) if changes else math.nan,
        "worst_change": round(max(changes), 4) if changes else math.nan,
        "new_crashes": new_crashes,
        "n_cases": len(changes),
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        f"{'scenario':14s} {'controller':10s} {'status':10s} "
        f"{'x cm':>7s} {'y cm':>7s} {'z cm':>7s} {'worst':>7s} {'max err':>8s}"
    ]
    for r in rows:
        rms = r["rms_m"]
        lines.append(
            f"{r['scenario']:14s} {r['controller']:10s} {r['status']:10s} "
            f"{rms['x'] * 100:7.2f} {rms['y'] * 100:7.2f} {rms['z'] * 100:7.2f} "
            f"{r['worst_rms_m'] * 100:7.2f} {r['max_error_m'] * 100:8.1f}"
        )
    return "\n".join(lines)


def plot_suite(
    rows: list[dict[str, Any]], traces: dict[tuple[str, str], dict[str, list[float]]], path: Path
) -> None:
    """PNG: worst-axis RMS per scenario and controller (crashes hatched), and the adaptive-gain
    norms and tracking error over time of the first rotor-fault case (:func:`run_suite`'s
    traces)."""
    if path.suffix.lower() != ".png":
        raise ConfigError(f"--plot {path}: expected a .png file name")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(dict.fromkeys(r["scenario"] for r in rows))
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    by = {(r["scenario"], r["controller"]): r for r in rows}
    fig, axes = plt.subplots(2, 1, figsize=(11, 8))
    width = 0.8 / max(len(ctrls), 1)
    for j, c in enumerate(ctrls):
        vals = [100 * by[(n, c)]["worst_rms_m"] if (n, c) in by else 0.0 for n in names]
        hatch = ["//" if (n, c) in by and by[(n, c)]["crashed"] else "" for n in names]
        bars = axes[0].bar(np.arange(len(names)) + j * width, vals, width, label=c)
        for bar, h in zip(bars, hatch):
            bar.set_hatch(h)
    axes[0].set_xticks(np.arange(len(names)) + 0.4 - width / 2, names, rotation=30, ha="right")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("worst-axis RMS, cm (hatched: crashed)")
    axes[0].legend()
    fault = fault_case(names)
    ax = axes[1]
    for c in ctrls:
        tr = traces.get((fault, c))
        if tr is None:
            continue
        ax.plot(tr["t_s"], 100 * np.asarray(tr["error_m"]), label=f"{c}: |position error|, cm")
        for key in ("k_long_norm", "k_lat_norm", "k_dyn_norm"):
            if key in tr:
                ax.plot(tr["t_s"], tr[key], "--", label=f"{c}: {key}")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xlabel("t, s")
    ax.set_title(f"{fault}: tracking error and adaptive-gain norms")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = path.resolve()
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
