"""Log benchmarks: prints figures, asserts nothing.

1. Sustained write rate of :class:`flight.log.recorder.Recorder` while generating a one-hour
   100 Hz flight (``/state``, ``/reference``, ``/command``, ``/timing``: 1.44 M JSON messages).
2. Time to open that file and plot the ``flight`` preset to PNG (target < 2 s), and the parts.
3. PX4 ULog load time through ``read_log`` against pyulog alone (target ratio <= 1.5), for the
   three shared files; also with every topic turned into a DataFrame.

Run: ``python benchmarks/bench_log.py [--minutes 60] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flight.log import read_log  # noqa: E402
from flight.log.plots import plot  # noqa: E402
from flight.log.recorder import Recorder  # noqa: E402

ULOGS = ROOT / "tests" / "data" / "ulog"


def generate_flight(path: Path, minutes: float, rate_hz: float = 100.0) -> dict[str, float]:
    """Write a synthetic flight tick by tick (as the runner does) and time it."""
    n = int(minutes * 60 * rate_hz)
    rng = np.random.default_rng(0)
    t = np.arange(n) / rate_hz
    pos = np.column_stack([np.sin(t / 20), np.cos(t / 30), -1.0 - 0.1 * np.sin(t / 5)])
    noise = rng.normal(scale=0.01, size=(n, 3))
    q = np.column_stack([np.ones(n), 0.01 * rng.normal(size=(n, 3))])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    omega = rng.normal(scale=0.1, size=(n, 3))
    u = rng.uniform(size=(n, 4))
    pos_l, noisy_l, q_l, om_l, u_l, t_l = (
        (pos + noise).tolist(),
        pos.tolist(),
        q.tolist(),
        omega.tolist(),
        u.tolist(),
        t.tolist(),
    )
    zero3 = [0.0, 0.0, 0.0]
    start = time.perf_counter()
    with Recorder(path, "flight", {"config": {"benchmark": True}}, {}) as rec:
        for i in range(n):
            ti = t_l[i]
            rec.write(
                "/state",
                ti,
                {
                    "pos_ned_m": pos_l[i],
                    "vel_ned_m_s": zero3,
                    "q_wxyz": q_l[i],
                    "omega_frd_rad_s": om_l[i],
                },
            )
            rec.write(
                "/reference", ti, {"pos_ned_m": noisy_l[i], "vel_ned_m_s": zero3, "yaw_rad": 0.0}
            )
            rec.write("/command", ti, {"u": u_l[i]})
            rec.write("/timing", ti, {"dt_s": 0.01, "compute_s": 0.0004})
        messages = rec.message_count
    wall = time.perf_counter() - start
    size = path.stat().st_size
    return {
        "messages": messages,
        "write_s": wall,
        "msg_per_s": messages / wall,
        "file_mb": size / 1e6,
        "mb_per_s": size / 1e6 / wall,
    }


def open_and_plot(path: Path, out: Path) -> dict[str, float]:
    """Wall and CPU seconds (CPU: all threads of this process; less sensitive to a busy machine)."""
    c0, t0 = time.process_time(), time.perf_counter()
    log = read_log(path)
    t1 = time.perf_counter()
    plot(log, "flight", out)
    c2, t2 = time.process_time(), time.perf_counter()
    return {"open_s": t1 - t0, "plot_s": t2 - t1, "open_and_plot_s": t2 - t0, "cpu_s": c2 - c0}


def best_of(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def ulog_ratio(repeat: int) -> dict[str, dict[str, float]]:
    from pyulog import ULog

    out = {}
    for file in sorted(ULOGS.glob("*.ulg")):
        pyulog_s = best_of(lambda f=file: ULog(str(f)), repeat)
        open_s = best_of(lambda f=file: read_log(f), repeat)

        def full(f: Path = file) -> None:
            log = read_log(f)
            for name in log.topics:
                log.topics[name]

        full_s = best_of(full, repeat)
        out[file.name] = {
            "pyulog_s": pyulog_s,
            "read_log_s": open_s,
            "ratio": open_s / pyulog_s,
            "read_log_all_frames_s": full_s,
            "ratio_all_frames": full_s / pyulog_s,
        }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--minutes", type=float, default=60.0, help="length of the generated flight"
    )
    parser.add_argument(
        "--repeat", type=int, default=5, help="repeats for the ULog timings (best of)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        metavar="FILE.mcap",
        help="keep the generated flight there; if it exists, reuse it (no write figure)",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.keep or Path(tmp) / "hour.mcap"
        if args.keep is not None and args.keep.exists():
            write = {
                "messages": 0,
                "write_s": 0.0,
                "msg_per_s": 0.0,
                "file_mb": path.stat().st_size / 1e6,
                "mb_per_s": 0.0,
            }
        else:
            write = generate_flight(path, args.minutes)
        first = open_and_plot(path, Path(tmp) / "hour.png")
        second = open_and_plot(path, Path(tmp) / "hour2.png")  # warm caches (imports, page cache)
    ulog = ulog_ratio(args.repeat)
    load = os.getloadavg()
    result = {
        "load_avg_1_5_15": load,
        "write": write,
        "open_plot_first": first,
        "open_plot_warm": second,
        "ulog": ulog,
        "minutes": args.minutes,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"machine load average (1/5/15 min): {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores"
    )
    if write["messages"]:
        print(
            f"generated {args.minutes:g} min at 100 Hz: {write['messages']} messages, {write['file_mb']:.1f} MB"
        )
        print(
            f"sustained write: {write['msg_per_s']:,.0f} msg/s, {write['mb_per_s']:.2f} MB/s (file bytes)"
        )
    else:
        print(f"reused {args.keep} ({write['file_mb']:.1f} MB); no write figure")
    for name, r in (("first", first), ("warm", second)):
        print(
            f"open + plot flight preset ({name}): {r['open_and_plot_s']:.2f} s wall, {r['cpu_s']:.2f} s CPU (open {r['open_s']:.2f} s, plot {r['plot_s']:.2f} s; target < 2 s)"
        )
    for name, r in ulog.items():
        print(
            f"ULog {name}: pyulog {1e3 * r['pyulog_s']:.1f} ms, read_log {1e3 * r['read_log_s']:.1f} ms, ratio {r['ratio']:.2f} (target <= 1.5); with all DataFrames {r['ratio_all_frames']:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
