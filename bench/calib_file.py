"""The calibration file ``calib_data/<rig>/<timestamp>.json`` (format: ``calib_data/README.md``).

Schema version 1: ``maps`` U1..U4 (inverse maps, what the controllers load) each with ``input``,
``output``, ``degree``, ``coefficients`` (ascending powers of the input), ``valid_range``,
``monotonic_range``, ``residual_rms``, ``r2``, ``n_points``; additively also ``covariance`` and
``dof`` (the confidence band) and ``hysteresis``; ``forward_maps`` with the same fields for
quantity(U). Written atomically; never edited by hand.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.files import atomic_write_text, sha256_file
from bench.fitting.maps import StandFit
from bench.fitting.polymap import PolyMap
from flight.errors import CalibrationError

SCHEMA_VERSION = 1


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else x


def map_to_json(m: PolyMap, hysteresis: float = float("nan")) -> dict[str, Any]:
    return {
        "input": m.input,
        "output": m.output,
        "degree": m.degree,
        "coefficients": list(m.coefficients),
        "valid_range": list(m.valid_range),
        "monotonic_range": list(m.monotonic_range),
        "residual_rms": _num(m.residual_rms),
        "r2": _num(m.r2),
        "n_points": m.n_points,
        "covariance": [list(r) for r in m.covariance],
        "dof": m.dof,
        "hysteresis": _num(hysteresis),
    }


def map_from_json(raw: dict[str, Any], where: str) -> PolyMap:
    try:
        return PolyMap(
            input=str(raw["input"]),
            output=str(raw.get("output", "")),
            degree=int(raw.get("degree", len(raw["coefficients"]) - 1)),
            coefficients=tuple(float(c) for c in raw["coefficients"]),
            valid_range=_pair(raw["valid_range"]),
            monotonic_range=_pair(raw.get("monotonic_range", raw["valid_range"])),
            residual_rms=float(raw.get("residual_rms") or "nan"),
            r2=float(raw.get("r2") or "nan"),
            n_points=int(raw.get("n_points", 0)),
            covariance=tuple(tuple(float(v) for v in r) for r in raw.get("covariance", [])),
            dof=int(raw.get("dof", 0)),
        )
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise CalibrationError(f"{where}: bad map: {err}") from err


def _pair(raw: Any) -> tuple[float, float]:
    lo, hi = raw
    return (float(lo), float(hi))


def timestamp_utc() -> str:
    return datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")


def calibration_document(
    fit: StandFit, rig: str, source_log: Path | None, software_version: str
) -> dict[str, Any]:
    """The JSON document of a fit (see module doc)."""
    hyst = fit.hysteresis()
    src = (
        {"path": str(source_log), "sha256": sha256_file(source_log)}
        if source_log is not None and Path(source_log).is_file()
        else {"path": None, "sha256": None}
    )
    return {
        "schema_version": SCHEMA_VERSION,
        "rig": rig,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "source_log": src,
        "software_version": software_version,
        "maps": {k: map_to_json(m, hyst.get(k, float("nan"))) for k, m in fit.inverse.items()},
        "forward_maps": {k: map_to_json(m) for k, m in fit.forward.items()},
    }


def write_calibration(
    fit: StandFit,
    rig: str,
    out_root: Path,
    source_log: Path | None,
    software_version: str,
    stamp: str | None = None,
) -> Path:
    """Write ``out_root/<rig>/<timestamp>.json`` atomically and return its path."""
    doc = calibration_document(fit, rig, source_log, software_version)
    path = Path(out_root) / rig / f"{stamp or timestamp_utc()}.json"
    n = 1
    while path.exists():
        path = path.with_name(f"{stamp or timestamp_utc()}-{n}.json")
        n += 1
    atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
    return path


def read_calibration_maps(path: Path) -> dict[str, PolyMap]:
    """The inverse maps of a calibration file (bench's own reader, for comparisons and plots)."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise CalibrationError(f"{path}: cannot read calibration: {err}") from err
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise CalibrationError(
            f"{path}: schema_version {doc.get('schema_version')!r}, expected {SCHEMA_VERSION}"
        )
    return {k: map_from_json(v, f"{path}: maps.{k}") for k, v in doc.get("maps", {}).items()}
