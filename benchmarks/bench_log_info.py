"""``qrbp log info`` on a one-hour flight: from the recorder's index against the full scan.

Writes a synthetic one-hour 100 Hz flight through the real :class:`flight.log.recorder.Recorder`
(``/state``, ``/reference``, ``/command``, ``/timing``, as the runner writes them; the generator
of ``benchmarks/bench_log.py``) into a temporary folder, then times the whole
``qrbp log info FILE`` process (median of 3) on the fast path and with ``--scan``. Target: the
fast path at most 1 s. Prints figures, asserts nothing.

Run: ``python benchmarks/bench_log_info.py [--minutes 60] [--repeat 3] [--json]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_log import generate_flight  # noqa: E402


def time_info(path: Path, extra: list[str], repeat: int) -> tuple[float, str]:
    """Median wall time of the whole ``qrbp log info`` process, and its output."""
    times, out = [], ""
    for _ in range(repeat):
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "qrbp", "log", "info", str(path), "--json", *extra],
            capture_output=True,
            text=True,
            check=True,
        )
        times.append(time.perf_counter() - start)
        out = proc.stdout
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "flight.mcap"
        write = generate_flight(path, args.minutes)
        fast_s, fast_out = time_info(path, [], args.repeat)
        scan_s, scan_out = time_info(path, ["--scan"], args.repeat)
    result = {
        "minutes": args.minutes,
        "messages": write["messages"],
        "file_mb": round(write["file_mb"], 1),
        "write_s": round(write["write_s"], 2),
        "info_fast_s": round(fast_s, 3),
        "info_scan_s": round(scan_s, 3),
        "scan_over_fast": round(scan_s / fast_s, 1),
        "same_output": fast_out == scan_out,
        "target_fast_s": 1.0,
    }
    if args.json:
        print(json.dumps(result))
        return
    print(f"one {args.minutes:g}-minute flight: {result['messages']} messages, "
          f"{result['file_mb']} MB, written in {result['write_s']} s")  # fmt: skip
    print(f"qrbp log info (index):  {fast_s:.3f} s median of {args.repeat}  (target <= 1 s)")
    print(f"qrbp log info --scan:   {scan_s:.3f} s median of {args.repeat}")
    print(f"scan / index: {result['scan_over_fast']}x; same output: {result['same_output']}")


if __name__ == "__main__":
    main()
