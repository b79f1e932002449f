"""Start-up of the ``qrbp`` commands a user waits for, whole processes as a user runs them.

For each of ``qrbp simulate --profile hover --json``, ``qrbp log info FILE``, ``qrbp fly --help``
and ``qrbp --help`` it prints the median over N runs of the whole process (wall clock, and the
child's CPU time, which on a shared machine is what the code itself costs), the time to import the
command's module in a fresh interpreter, and for ``simulate`` the time from the process's launch
to the end of the first controller tick. The numba kernels and the controller-design cache are
warmed by one untimed run first. Target: whole ``simulate`` process at most 1.0 s median.

Run: ``python benchmarks/bench_startup.py [-n 5] [--json]`` (prints figures; no assertions).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ULOG = ROOT / "tests" / "data" / "ulog" / "sample_log_small.ulg"

COMMANDS: dict[str, tuple[list[str], str | None]] = {
    "qrbp simulate --profile hover --json": (
        ["simulate", "--profile", "hover", "--json"],
        "qrbp.commands.simulate",
    ),
    f"qrbp log info {ULOG.relative_to(ROOT)}": (["log", "info", str(ULOG)], "qrbp.commands.log"),
    "qrbp fly --help": (["fly", "--help"], "qrbp.commands.fly"),
    "qrbp --help": (["--help"], None),
}

# The child of the first-tick measurement: the `qrbp` command itself, with run_simulation wrapped
# to report the wall-clock time of its first progress call (after the first controller tick and
# its physics step). Wrapped before qrbp.commands.simulate binds the name.
FIRST_TICK_CHILD = """
import resource, sys, time
import flight.simulate as fs
_run = fs.run_simulation
def run_simulation(*a, **kw):
    inner = kw.get("progress")
    seen = []
    def progress(t, total):
        if not seen:
            seen.append(1)
            r = resource.getrusage(resource.RUSAGE_SELF)
            print(f"FIRST_TICK {time.time():.6f} {r.ru_utime + r.ru_stime:.6f}", file=sys.stderr,
                  flush=True)
        if inner is not None:
            inner(t, total)
    kw["progress"] = progress
    return _run(*a, **kw)
fs.run_simulation = run_simulation
from qrbp.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(argv: list[str]) -> tuple[float, float, str]:
    """(wall s, child CPU s, stderr) of one process."""
    c0 = _child_cpu()
    t0 = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, env=_env(), cwd=ROOT)
    wall = time.perf_counter() - t0
    if out.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(argv)} exited {out.returncode}: {out.stderr.strip()[-400:]}")
    return wall, _child_cpu() - c0, out.stderr


def whole_process(args: list[str], n: int) -> dict[str, float]:
    walls, cpus = [], []
    for _ in range(n):
        wall, cpu, _ = _run([sys.executable, "-m", "qrbp", *args])
        walls.append(wall)
        cpus.append(cpu)
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus)}


def import_time(module: str, n: int) -> float:
    """Median time to import ``module`` in a fresh interpreter (after the interpreter's start)."""
    code = (
        "import time; t = time.perf_counter(); import " + module + "; "
        "print(time.perf_counter() - t)"
    )
    times = []
    for _ in range(n):
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True
        )
        times.append(float(out.stdout.strip()))
    return statistics.median(times)


def first_tick(args: list[str], n: int) -> tuple[float, float]:
    """Medians of the wall time from launching the process to the end of the first controller
    tick, and of the process's CPU time until then."""
    times, cpus = [], []
    for _ in range(n):
        t0 = time.time()
        _, _, err = _run([sys.executable, "-c", FIRST_TICK_CHILD, *args])
        line = next(ln for ln in err.splitlines() if ln.startswith("FIRST_TICK "))
        times.append(float(line.split()[1]) - t0)
        cpus.append(float(line.split()[2]))
    return statistics.median(times), statistics.median(cpus)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=5, help="runs per figure (median)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args()
    _run([sys.executable, "-m", "qrbp", *COMMANDS["qrbp simulate --profile hover --json"][0]])
    bare = whole_process_python(a.n)
    report: dict[str, object] = {
        "loadavg_1min": round(os.getloadavg()[0], 2),
        "cores": os.cpu_count(),
        "python_startup_s": round(bare, 3),
        "commands": {},
    }
    rows: dict[str, dict[str, float]] = {}
    for label, (args, module) in COMMANDS.items():
        row = whole_process(args, a.n)
        if module is not None:
            row["import_s"] = import_time(module, a.n)
        if args[0] == "simulate":
            row["first_tick_s"], row["first_tick_cpu_s"] = first_tick(args, a.n)
        rows[label] = {k: round(v, 3) for k, v in row.items()}
    report["commands"] = rows
    report["loadavg_1min_end"] = round(os.getloadavg()[0], 2)
    if a.json:
        print(json.dumps(report))
        return 0
    print(
        f"start-up, median of {a.n} (load average {report['loadavg_1min']} -> "
        f"{report['loadavg_1min_end']} on {report['cores']} cores; a bare "
        f"`python -c pass` takes {bare:.3f} s)"
    )
    for label, row in rows.items():
        parts = [f"whole process {row['wall_s']:.3f} s wall, {row['cpu_s']:.3f} s CPU"]
        if "import_s" in row:
            parts.append(f"import of the command module {row['import_s']:.3f} s")
        if "first_tick_s" in row:
            parts.append(
                f"first controller tick at {row['first_tick_s']:.3f} s wall, "
                f"{row['first_tick_cpu_s']:.3f} s CPU"
            )
        print(f"  {label}: " + "; ".join(parts))
    sim = rows["qrbp simulate --profile hover --json"]
    print(
        f"  target: whole simulate process <= 1.0 s median: "
        f"{'met' if sim['wall_s'] <= 1.0 else 'NOT met'} by wall clock, "
        f"{'met' if sim['cpu_s'] <= 1.0 else 'NOT met'} by CPU time"
    )
    return 0


def whole_process_python(n: int) -> float:
    walls = [_run([sys.executable, "-c", "pass"])[0] for _ in range(n)]
    return statistics.median(walls)


if __name__ == "__main__":
    raise SystemExit(main())
