"""Every option of every ``qrbp`` command refuses bad values before anything runs.

Generated: the walk of ``tests/cli/test_options.py`` reaches every parser, every option that
takes a value must be checked (argparse ``choices`` or a check of ``qrbp/commands/options.py``),
and each is fed the bad values of its kind (negative, zero, NaN, inf, huge, wrong type, a missing
file, an unreadable one, random bytes, a folder, a port in use, ...). Each must end in exit 2,
at most 3 lines on stderr naming the option, no traceback, and nothing written in the working
folder. The command line goes through ``qrbp.cli.main`` in this process; a value the parser
accepts fails the test before the command could run.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from qrbp import cli
from qrbp.cli import main
from qrbp.commands import options
from qrbp.commands.options import Check, is_deprecated
from tests.cli.test_options import PARSERS, options_of

DATA = Path(__file__).resolve().parents[1] / "data"
LOG = str(DATA / "ulog" / "sample_log_small.ulg")

#: the arguments a parser requires besides the one under test (valid values; {journal}: a file)
REQUIRED: dict[str, list[str]] = {
    "qrbp bench calibrate": ["r1-thrust", "--masses", "0,1"],
    "qrbp bench fixture": ["step-roll"],
    "qrbp bench fit": ["{journal}"],
    "qrbp log info": [LOG],
    "qrbp log plot": [LOG, "--out", "x.png"],
    "qrbp log export": [LOG, "--csv", "out"],
    "qrbp log compare": [LOG, LOG],
    "qrbp link check": ["dds:0"],
}
#: a positional under test: the arguments before it and after it
AROUND_POSITIONAL: dict[str, tuple[list[str], list[str]]] = {
    "qrbp bench calibrate": ([], ["--masses", "0,1"]),
    "qrbp bench fixture": (["compare"], []),
    "qrbp log plot": ([], ["--out", "x.png"]),
    "qrbp log export": ([], ["--csv", "out"]),
    "qrbp log compare": ([], [LOG]),
}
EXCLUSIVE = {"--csv", "--parquet"}
"""Options of a required either-or group (the other one is then left out)."""


@functools.cache
def _cached_parser(selected: str | None) -> argparse.ArgumentParser:
    """``qrbp.cli.build_parser``, built once per command (a parser parses many times)."""
    return BUILD_PARSER(selected)


BUILD_PARSER = cli.build_parser


class Accepted(BaseException):
    """The parser accepted a bad value (a BaseException: the CLI's handlers do not catch it)."""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """Bad files, outside the working folder; a port something listens on."""
    d = tmp_path_factory.mktemp("bad-files")
    (d / "folder").mkdir()
    rng = bytes(range(256))[::-1] * 8  # not UTF-8, not JSON, TOML, MCAP, ULog or CSV
    for suffix in ("", ".toml", ".json", ".mcap", ".jsonl", ".npy", ".csv"):
        (d / f"random{suffix}").write_bytes(rng)
    (d / "unreadable.json").write_text("{}")
    (d / "unreadable.json").chmod(0)
    (d / "a-file").write_text("x")
    (d / "journal.jsonl").write_text("{}\n")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        yield {
            "dir": str(d),
            "folder": str(d / "folder"),
            "file": str(d / "a-file"),
            "busy_port": str(busy.getsockname()[1]),
            "journal": str(d / "journal.jsonl"),
        }
    (d / "unreadable.json").chmod(0o600)


def number_values(check: options.Number) -> list[str]:
    values = ["nan", "inf", "-inf", "abc", ""]
    if check.integer:
        values += ["1.5", "99999999999999999999"]
    else:
        values += ["1e999"]
    if not math.isinf(check.lo):
        values.append("-1" if check.lo >= 0 else f"{check.lo - 1:g}")
    if check.lo > 0 or (check.lo == 0 and check.lo_open):
        values.append("0")
    if not math.isinf(check.hi):
        values.append(str(int(check.hi) * 10 + 1) if check.integer else f"{check.hi * 10 + 1:g}")
    return values


def bad_values(check: Check, f: dict[str, str]) -> list[str]:
    """The bad values of a check's kind."""
    text = ["", "a\x01b"]
    if isinstance(check, options.Number):
        return number_values(check)
    if isinstance(check, options.Numbers):
        values = ["abc", "1,,2", "nan", "1,inf", ""]
        values += [f"{v}" for v in number_values(check.each) if v not in ("", "abc")]
        if check.n is not None:
            values.append(",".join(["0.5"] * (check.n + 1)))
        return values
    if isinstance(check, options.Port):
        return ["99999", "-1", "65536", "abc", f["busy_port"]]
    if isinstance(check, options.InputFile):
        suffix = check.suffixes[0] if check.suffixes else ".json"
        values = [f"{f['dir']}/missing{suffix}", f"{f['dir']}/random{suffix}", ""]
        if check.suffixes:
            values.append(f["file"])  # a file of the wrong kind
        if not check.folder:
            values.append(f["folder"])
        if os.geteuid() != 0:  # root reads a chmod-000 file: random bytes stand in for it
            values.append(f"{f['dir']}/unreadable.json")
        return values
    if isinstance(check, options.OutputFile):
        suffix = check.suffixes[0] if check.suffixes else ".out"
        values = [f"/nonexistent/x{suffix}", f["folder"], "/dev/null", f"{f['file']}/x{suffix}", ""]
        if check.suffixes:
            values.append(f"{f['dir']}/x.wrong-suffix")
        return values
    if isinstance(check, options.OutputDir):
        return [f["file"], "/dev/null", f"{f['file']}/sub", ""]
    if isinstance(check, options.Name):
        if check.path_suffix is None:
            return ["nosuch-name", *text]
        s = check.path_suffix
        return ["nosuch-name", f"{f['dir']}/missing{s}", f"{f['dir']}/random{s}"]
    if isinstance(check, options.Text):
        if check.kind == "file":
            return [f"{f['dir']}/missing.toml", f"{f['dir']}/random.toml", f["folder"], ""]
        values = ["a\x01b"] if check.empty else text
        if check.check is not None:
            values.append("%%not-valid%%")
        return values
    raise AssertionError(f"no bad values for the check {check!r}")


def cases() -> list[tuple[str, argparse.Action]]:
    out = []
    for path, parser in PARSERS:
        for action in [*options_of(parser), *positionals(parser)]:
            if action.nargs == 0 or is_deprecated(action):
                continue
            out.append((path, action))
    return out


def positionals(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        a
        for a in parser._actions
        if not a.option_strings and not isinstance(a, argparse._SubParsersAction)
    ]


CASES = cases()


def test_the_walk_finds_the_options_of_every_command() -> None:
    names = {(path, (a.option_strings or [a.dest])[0]) for path, a in CASES}
    for expected in (("qrbp gcs", "--port"), ("qrbp simulate", "--seed"),
                     ("qrbp bench dry-run", "--settle"), ("qrbp bench calibrate", "--masses"),
                     ("qrbp fly", "--out"), ("qrbp sim", "--can"), ("qrbp log info", "file"),
                     ("qrbp bench fixture", "--amplitude-deg")):  # fmt: skip
        assert expected in names
    assert len(CASES) > 150


@pytest.mark.parametrize(
    ("path", "action"), CASES, ids=[f"{p} {(a.option_strings or [a.dest])[0]}" for p, a in CASES]
)
def test_every_value_is_checked_while_parsing(path: str, action: argparse.Action) -> None:
    assert action.choices is not None or isinstance(action.type, Check), (
        f"{path} {(action.option_strings or [action.dest])[0]}: no check of its value "
        "(give it a type= from qrbp/commands/options.py, or choices)"
    )


def run_refused(
    argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[int | str | None, str]:
    original = options.Parser.parse_args

    def parse_or_fail(self: argparse.ArgumentParser, *a: object, **k: object) -> object:
        original(self, *a, **k)  # type: ignore[arg-type]
        raise Accepted(f"accepted: {argv}")

    monkeypatch.setattr(options.Parser, "parse_args", parse_or_fail)
    monkeypatch.setattr(cli, "build_parser", _cached_parser)
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("path", "action"),
    [(p, a) for p, a in CASES if a.choices is None],
    ids=[f"{p} {(a.option_strings or [a.dest])[0]}" for p, a in CASES if a.choices is None],
)
def test_bad_values_are_refused_in_one_line(
    path: str,
    action: argparse.Action,
    files: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert isinstance(action.type, Check)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QRBP_CRASH_DIR", str(tmp_path / "crashes"))
    words = path.split()[1:]
    name = action.option_strings[0] if action.option_strings else None
    failures = []
    for value in bad_values(action.type, files):
        if name is not None:
            required = [a.format(**files) for a in REQUIRED.get(path, [])]
            if name in EXCLUSIVE:
                required = [a for a in required if a not in EXCLUSIVE and a != "out"]
            argv = [*words, *required, f"{name}={value}"]
        else:
            before, after = AROUND_POSITIONAL.get(path, ([], []))
            argv = [*words, *before, value, *after]
        try:
            code, err = run_refused(argv, monkeypatch, capsys)
        except Accepted:
            failures.append(f"{value!r}: accepted")
            continue
        lines = err.strip().splitlines()
        shown = name or str(action.metavar or action.dest)
        if code != 2 or "Traceback" in err or not 1 <= len(lines) <= 3 or shown not in err:
            failures.append(f"{value!r}: exit {code}, stderr {err!r}")
        left = sorted(p.name for p in tmp_path.iterdir())
        if left:
            failures.append(f"{value!r}: wrote {left}")
    assert not failures, f"{path} {name}:\n" + "\n".join(failures)
