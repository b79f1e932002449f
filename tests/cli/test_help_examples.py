"""Every example of every ``--help`` and of README.md's command blocks runs.

The examples are read from the parsers' epilogs (the walk of ``tests/cli/test_options.py``: a
command or example added later is tested without touching this file) and from README.md (its
fenced blocks and the first column of its command table, optional ``[...]`` parts left out).
An example is the text of an epilog line from ``qrbp`` up to two spaces or `` # `` (the
description). A line ending in ``&`` starts a background process for the example on the next
line, as ``qrbp sim & qrbp fly ...`` does on one line.

Examples marked ``(hardware)`` (a real vehicle or stand) or ``(LAN)`` (serves beyond loopback)
in their description are parsed, not run. Every other example runs through bash, with ``qrbp``
as ``python -m qrbp`` of this tree, in one temporary folder per help text (in order: a later
example may read what an earlier one wrote), holding a ``tests`` link to the repository's tests
so repository paths resolve; it must exit 0 without a traceback.

Short durations: :data:`SHORTER` is the one table of changes made to an example before it runs
(a stop time for servers, fewer Monte Carlo vehicles, coarser stand grids, a lower exploration
target, lockstep for ``qrbp fly`` on the in-process simulated vehicle) and :func:`isolate`
moves fixed ports and DDS domains to free ones on 127.0.0.1, so the examples can run beside
other tests. Inputs an example names but no example writes come
from :data:`INPUTS`.
"""

from __future__ import annotations

import os
import random
import re
import shlex
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from qrbp.cli import COMMANDS, build_parser
from tests.cli.test_options import PARSERS

REPO = Path(__file__).resolve().parents[2]
PARSE_ONLY = ("(hardware)", "(LAN)")
DESCRIPTION = re.compile(r"\s{2,}(?!qrbp\b)|\s+#\s")
TIMEOUT_S = 900.0

#: (pattern, added arguments) per example, in order; each matching example gets the arguments
SHORTER: list[tuple[str, str]] = [
    (r"^qrbp gcs\b", "--exit-after 4"),
    # the in-process simulated vehicle paced by its answers: a loaded test machine cannot make
    # the real-time loop's ticks late (the watchdog would rightly abort)
    (r"^qrbp fly\b(?!.*--connect)(?!.*--lockstep)", "--lockstep"),
    (r"^qrbp sim\b(?!.*--duration)", "--duration 4"),
    (r"^qrbp bench (characterize|thrust|mx|my|mz)\b",
     "--settle 0.1 --average 0.1 --directions up --thrust-u1 0.2,0.3,0.4,0.5,0.6,0.8 "
     "--moment-u1 0.5 --u2=-0.4,-0.2,0,0.2,0.4 --u3=-0.4,-0.2,0,0.2,0.4 "
     "--u4=-0.3,-0.15,0,0.15,0.3"),
    (r"^qrbp bench fixture (?!compare|--help|.*--dry-run)", "--duration 1"),
    (r"^qrbp plan bench-paths\b", "--repeats 1 --obstacles 2"),
    (r"^qrbp plan bench-octree\b", "--maps 1 --repeats 1"),
    (r"^qrbp plan bench-regions\b", "--paths 1 --stride 8"),
    (r"^qrbp plan explore\b", "--target 0.3"),
]  # fmt: skip
#: README.md's table names a log ``FILE``: this one of the repository stands in for it
README_LOG = "tests/data/ulog/sample_log_small.ulg"
#: replaced in an example before it runs: fewer vehicles in a Monte Carlo study
REPLACE: list[tuple[str, str]] = [(r"--monte-carlo \d+", "--monte-carlo 2")]
#: files an example reads that no earlier example of its help writes: name -> how to make it
INPUTS: dict[str, list[str]] = {
    "run.mcap": ["qrbp simulate --out run.mcap"],
    "today.mcap": ["cp run.mcap today.mcap"],
    "last_week.mcap": ["qrbp simulate --mass-scale 1.1 --out last_week.mcap"],
    "flight.ulg": ["cp tests/data/ulog/sample_log_small.ulg flight.ulg"],
}


def examples_of(text: str) -> list[tuple[str, bool]]:
    """``(command, runs)`` of every example in a help text, background starters joined."""
    found: list[tuple[str, bool]] = []
    pending = ""
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped.startswith("qrbp "):
            continue
        command = DESCRIPTION.split(stripped, 1)[0].strip()
        runs = not any(mark in stripped for mark in PARSE_ONLY)
        if command.endswith("&"):
            pending = command + " "
            continue
        found.append((pending + command, runs))
        pending = ""
    return found


def readme_examples() -> list[tuple[str, bool]]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    commands: list[tuple[str, bool]] = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            for part in re.split(r"\s*&&\s*", line.split("  #")[0]):
                if part.startswith("qrbp "):
                    commands.append((part.strip(), True))
    for row in re.findall(r"^\| `(qrbp [^`]*)`(?: / `(qrbp [^`]*)`)? \|(.*)$", text, re.M):
        for command in row[:2]:
            if command:
                bare = re.sub(r"\s*\[[^]]*\]", "", command).strip()
                bare = re.sub(r"\bFILE\b", README_LOG, bare)
                commands.append((bare, not any(m in row[2] for m in PARSE_ONLY)))
    return commands


def epilog_groups() -> dict[str, list[tuple[str, bool]]]:
    groups: dict[str, list[tuple[str, bool]]] = {}
    seen: set[str] = set()
    for path, parser in PARSERS:
        key = parser.epilog or ""
        if key in seen:
            continue
        seen.add(key)
        if examples_of(key):
            groups[path] = examples_of(key)
    groups["README.md"] = readme_examples()
    return groups


GROUPS = epilog_groups()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def isolate(command: str) -> str:
    """Fixed ports, LAN addresses and DDS domains moved to free ones on loopback."""
    ports = {p: free_port() for p in set(re.findall(r":(14540|14550|14560|29536)\b", command))}
    for old, new in ports.items():
        command = re.sub(rf":{old}\b", f":{new}", command)
    if "qrbp sim" in command and "--connect" not in command.split("&")[0] and "14540" in ports:
        # `qrbp sim` sends to 127.0.0.1:14540 by default: to the moved port instead
        command = re.sub(
            r"^qrbp sim\b", f"qrbp sim --connect udpout:127.0.0.1:{ports['14540']}", command
        )
    command = command.replace("0.0.0.0", "127.0.0.1")
    domain = random.randint(100, 200)
    command = re.sub(r"--dds-domain \d+", f"--dds-domain {domain}", command)
    return re.sub(r"\bdds:\d+", f"dds:{domain}", command)


def shortened(command: str) -> str:
    """The example as it runs: the last (foreground) process with :data:`SHORTER`'s arguments;
    a background process runs until the example ends (bash's EXIT trap stops it)."""
    *background, last = re.split(r"\s*&\s+", command)
    for pattern, replacement in REPLACE:
        last = re.sub(pattern, replacement, last)
    for pattern, extra in SHORTER:
        if re.search(pattern, last):
            last = f"{last} {extra}"
    return isolate(" & ".join([*background, last]))


READY = "Ctrl-C to stop"
"""What ``qrbp sim`` prints once it serves: the foreground process of an example starts then."""


def script_of(line: str) -> str:
    """bash lines of an example: a background process, a wait until it is ready, the rest."""
    *background, last = re.split(r"\s*&\s+", line)
    lines = []
    for i, part in enumerate(background):
        lines += [
            f"{part} 2> .background-{i}.err &",
            f"for _ in $(seq 1200); do grep -q {shlex.quote(READY)} .background-{i}.err "
            "2>/dev/null && break; sleep 0.5; done",
        ]
    return "\n".join([*lines, last])


def test_every_help_text_with_examples_is_found() -> None:
    assert {"qrbp gcs", "qrbp fly", "qrbp simulate", "qrbp sim", "qrbp bench",
            "qrbp bench fixture", "qrbp log", "qrbp link", "qrbp plan", "README.md"} <= set(GROUPS)  # fmt: skip
    assert sum(len(v) for v in GROUPS.values()) > 60
    assert ("qrbp sim --stand pendulum --lockstep & qrbp bench fixture pendulum-sine --connect "
            "udpin:127.0.0.1:14540 --arm --lockstep", True) in GROUPS["qrbp bench fixture"]  # fmt: skip
    assert ("qrbp fly --connect /dev/ttyACM0:921600", False) in GROUPS["qrbp fly"]
    assert ("qrbp fly --profile hover --arm", True) in GROUPS["README.md"]


def test_the_short_run_of_an_example_keeps_its_options() -> None:
    line = shortened("qrbp sim --dds-domain 7 & qrbp fly --connect dds:7 --arm")
    sim, fly = line.split(" & ")
    domain = re.search(r"--dds-domain (\d+)", sim).group(1)  # type: ignore[union-attr]
    assert sim == f"qrbp sim --dds-domain {domain}"
    assert fly == f"qrbp fly --connect dds:{domain} --arm"
    assert "--duration 4" in shortened("qrbp sim --lockstep")
    assert "14540" not in shortened("qrbp gcs --connect udpin:0.0.0.0:14540")
    assert shortened("qrbp simulate --monte-carlo 100 --json") == (
        "qrbp simulate --monte-carlo 2 --json"
    )


@pytest.mark.parametrize("group", list(GROUPS))
def test_every_example_not_run_parses(group: str) -> None:
    """The examples that are not run (hardware, LAN) are parsed (their inputs are checked)."""
    for command, runs in GROUPS[group]:
        if runs:
            continue
        for part in re.split(r"\s*&\s+", command):
            words = shlex.split(part.replace("$(openssl rand -hex 32)", "00" * 32))[1:]
            selected = next((w for w in words if not w.startswith("-")), None)
            parser = build_parser(selected if selected in COMMANDS else None)
            try:
                parser.parse_args(words)
            except SystemExit as exc:
                assert exc.code == 0 and "--help" in words, f"{group}: {part}"


def run_example(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``command`` through bash in ``cwd``; ``qrbp`` is a script that execs ``python -m qrbp``
    (so a background job is the qrbp process itself, and the EXIT trap stops it)."""
    bin_dir = cwd.parent / f"{cwd.name}-bin"
    if not bin_dir.is_dir():
        bin_dir.mkdir()
        shim = bin_dir / "qrbp"
        shim.write_text(f'#!/bin/sh\nexec {shlex.quote(sys.executable)} -m qrbp "$@"\n')
        shim.chmod(0o755)
    script = f"trap 'kill $(jobs -p) 2>/dev/null' EXIT\n{script_of(command)}\n"
    env = {**os.environ, "QRBP_CRASH_DIR": str(cwd / ".crashes"), "TQDM_DISABLE": "1"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env["PATH"] = os.pathsep.join([str(bin_dir), env["PATH"]])
    return subprocess.run(
        ["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=TIMEOUT_S, stdin=subprocess.DEVNULL,
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.timeout(4 * TIMEOUT_S)
@pytest.mark.parametrize("group", list(GROUPS))
def test_every_example_runs(group: str, tmp_path: Path) -> None:
    (tmp_path / "tests").symlink_to(REPO / "tests")
    failures = []
    for command, runs in GROUPS[group]:
        if not runs:
            continue
        for name, make in INPUTS.items():
            if (
                re.search(rf"(?<![\w/.-]){re.escape(name)}\b", command)
                and not (tmp_path / name).exists()
            ):
                for step in make:
                    made = run_example(step, tmp_path)
                    assert made.returncode == 0, f"making {name}: {made.stderr[-1500:]}"
        line = shortened(command)
        proc = run_example(line, tmp_path)
        if proc.returncode != 0 or "Traceback" in proc.stderr:
            failures.append(
                f"{line}\n  exit {proc.returncode}: {proc.stdout[-800:]}\n{proc.stderr[-1500:]}"
            )
            print(failures[-1], file=sys.stderr, flush=True)  # at once (a group runs minutes)
    assert not failures, f"{group}:\n" + "\n".join(failures)
    shutil.rmtree(tmp_path / ".crashes", ignore_errors=True)
