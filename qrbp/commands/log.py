"""``qrbp log``: offline review of MCAP, PX4 ULog and laboratory logs.

Sub-commands: ``info`` (summary, ``--json``), ``plot`` (presets to PNG/HTML), ``export``
(CSV/Parquet per topic), ``compare`` (two logs: metrics table and an overlay plot).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from qrbp.commands import options

EPILOG = """examples:
  qrbp log info run.mcap                       summary: channels, rates, modes, gaps, tracking RMS
  qrbp log info flight.ulg --json              the same as one JSON object
  qrbp log info run.mcap --scan                the same, read from every message (no index)
  qrbp log info tests/data/acsl_flight_logs/2024_07_23/flight_run_13_58_09   (a laboratory flight)
  qrbp log plot run.mcap --preset flight --out run.png     (Fig. 5.1-5.4 layout)
  qrbp log plot flight.ulg --out review.html               (Flight Review-like, by flight mode)
  qrbp log export run.mcap --csv out/run_csv
  qrbp log compare today.mcap last_week.mcap --out overlay.png

Formats are recognized from the content (not the extension). A file cut off mid-write (killed
recorder) is read up to its last complete chunk; 'info' says how much was recovered.
"""


def _detect(path: Path) -> str:
    from flight.log.reader import detect_format

    return detect_format(path)


LOG = options.InputFile(_detect, folder=True)
"""A log file or a laboratory flight folder, recognized from its content when given."""
FIGURE = options.OutputFile((".png", ".html"))


def register(parser: argparse.ArgumentParser) -> None:
    """Add the ``info``/``plot``/``export``/``compare`` sub-commands."""
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(
        dest="log_command", metavar="SUBCOMMAND", required=True, help="what to do with the log"
    )

    def add(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, epilog=EPILOG, formatter_class=options.HelpFormatter)

    log_help = "MCAP, PX4 ULog, or laboratory log (file or flight folder)"
    p = add("info", "summary of a log")
    p.add_argument("file", type=LOG, help=log_help)
    p.add_argument("--scan", action="store_true",
                   help="read every message even if the file has the recorder's index")  # fmt: skip
    options.output(p)
    p.set_defaults(func=run_info)

    p = add("plot", "plot a preset to PNG or HTML")
    p.add_argument("file", type=LOG, help=log_help)
    p.add_argument("--preset", choices=("flight", "bench", "attitude"), default="flight",
                   help="which panels")  # fmt: skip
    options.output(p, out_help="output .png (matplotlib) or .html (plotly)", metavar="FILE",
                   required=True, json_help="", out_type=FIGURE)  # fmt: skip
    p.set_defaults(func=run_plot)

    p = add("export", "write every topic (and the normalized states) as CSV or Parquet")
    p.add_argument("file", type=LOG, help=log_help)
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--csv", type=options.OutputDir(), metavar="DIR", help="one CSV per topic into DIR"
    )
    group.add_argument(
        "--parquet",
        type=options.OutputDir(),
        metavar="DIR",
        help="one Parquet file per topic into DIR",
    )
    options.overwrite_option(p)
    p.set_defaults(func=run_export)

    p = add("compare", "compare two logs: metrics table, overlay plot")
    p.add_argument("a", type=LOG, help="first log (drawn black)")
    p.add_argument("b", type=LOG, help="second log (drawn blue)")
    options.output(p, out_help="overlay plot .png or .html", metavar="FILE", out_type=FIGURE)
    p.set_defaults(func=run_compare)


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, bytes):
        return f"<{len(value)} bytes>"
    return value


def _print_json(obj: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(_clean(obj), allow_nan=False) + "\n")


def _info(path: Path, scan: bool) -> dict[str, Any]:
    """From the recorder's index when the file has one (no pandas import), else by reading it."""
    from flight.log.info_summary import indexed_summary

    info = None if scan else indexed_summary(path)
    if info is None:
        from flight.log import read_log
        from flight.log.metrics import summary

        info = summary(read_log(path))
    return info


def run_info(args: argparse.Namespace) -> int:
    info = _info(args.file, args.scan)
    if args.json:
        _print_json(info)
        return 0
    print(
        f"{info['file']}: {info['format']}, {info['duration_s']:.2f} s ({info['recovery']['detail']})"
    )
    if "recording" in info:
        rec = info["recording"]
        print(
            f"  recorded: kind={rec.get('kind')} qrbp {rec.get('software_version')} at {rec.get('start_utc')}"
        )
    if "calibration" in info:
        cal = info["calibration"]
        print(f"  calibration: {cal['file']} (rig {cal['rig']}, {cal['created_utc']}, "
              f"sha256 {cal['sha256']})")  # fmt: skip
    print(f"  {len(info['channels'])} channels:")
    for name in info["channels"]:
        rate = info["rates_hz"].get(name)
        gaps = info["gaps"].get(name)
        extra = f", {gaps['count']} gaps (longest {gaps['longest_s']:.2f} s)" if gaps else ""
        rate_text = f"{rate:8.1f} Hz" if rate is not None else "        -"
        print(f"    {name:40s} {info['message_counts'][name]:8d} msgs {rate_text}{extra}")
    if info["modes"]:
        print("  modes:")
        for m in info["modes"][:40]:
            print(f"    {m['start_s']:9.2f} - {m['end_s']:9.2f} s  {m['kind']}: {m['value']}")
    if "tracking_rms_m" in info:
        r = info["tracking_rms_m"]
        print(
            "  position tracking RMS: " + " / ".join(f"{k} {100 * v:.2f} cm" for k, v in r.items())
        )
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from flight.log import read_log
    from flight.log.plots import plot

    _check_plot(args)
    fig = plot(read_log(args.file), args.preset, args.out)
    options.wrote(args, f"plot ({len(fig.panels)} panels, preset {args.preset})", args.out)
    return 0


def _check_plot(args: argparse.Namespace) -> None:
    from flight.outputs import check_file

    check_file(args.out, option="--out", what="plot", suffixes=(".png", ".html"),
               overwrite=args.overwrite)  # fmt: skip


def run_export(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from flight.log import read_log
    from flight.log.export import export_tables
    from flight.outputs import check_folder

    out_dir: Path = args.csv or args.parquet
    kind = "csv" if args.csv else "parquet"
    check_folder(out_dir, option=f"--{kind}", what="export folder", overwrite=args.overwrite)

    def bar(items: list[Any]) -> Any:
        return tqdm(items, desc="export", unit="table", file=sys.stderr, disable=None)

    written = export_tables(read_log(args.file), out_dir, kind, bar)
    options.wrote(args, f"{written} {kind} files", out_dir)
    return 0


def _short(value: Any, width: int = 48) -> str:
    text = json.dumps(_clean(value))
    return text if len(text) <= width else text[: width - 3] + "..."


def run_compare(args: argparse.Namespace) -> int:
    from flight.log import read_log
    from flight.log.compare import compare, overlay_figure

    if args.out is not None:
        _check_plot(args)
    a, b = read_log(args.a), read_log(args.b)
    result = compare(a, b)
    if args.out is not None:
        from flight.log.plots import write_figure

        write_figure(overlay_figure(a, b), args.out)
        result["plot"] = str(args.out)
        options.wrote(args, "plot", args.out)
    if args.json:
        _print_json(result)
        return 0
    width = max(len(k) for k in result["metrics"]) if result["metrics"] else 10
    print(f"{'metric':{width}s}  {'A':>12s}  {'B':>12s}  {'B - A':>12s}")
    for key, row in result["metrics"].items():
        cells = [
            f"{v:12.4g}" if isinstance(v, float | int) else f"{'-':>12s}"
            for v in (row["a"], row["b"], row["diff"])
        ]
        print(f"{key:{width}s}  " + "  ".join(cells))
    if result["parameters_changed"]:
        print(f"{len(result['parameters_changed'])} parameters differ:")
        for name, (va, vb) in list(result["parameters_changed"].items())[:50]:
            print(f"  {name}: {_short(va)} -> {_short(vb)}")
    return 0
