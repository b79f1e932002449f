"""One spelling per concept across every ``qrbp`` parser; retired spellings still work, with a note.

The walk builds each command's parser as ``qrbp`` does (:func:`qrbp.cli.build_parser`) and goes
into every sub-subcommand, so a command added later is checked without touching this file.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterator

import pytest

from qrbp.cli import COMMANDS, build_parser
from qrbp.commands.options import RETIRED, is_deprecated, shows_default

#: spellings of one concept: at most one of each set may be a canonical option of a parser
SYNONYMS = (
    {"--rate-hz", "--rate", "--tick"},
    {"--connect", "--url", "--sim"},
    {"--sim-speed", "--speed"},
)
RETIRED_WORD = re.compile(r"(?<![\w-])(" + "|".join(map(re.escape, RETIRED)) + r")(?![\w-])")


def walk(
    parser: argparse.ArgumentParser, path: str
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk(sub, f"{path} {name}")


def command_parser(name: str) -> argparse.ArgumentParser:
    root = build_parser(name)
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def all_parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    return [p for name in COMMANDS for p in walk(command_parser(name), f"qrbp {name}")]


PARSERS = all_parsers()


def options_of(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        a
        for a in parser._actions
        if a.option_strings and not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)
    ]


def test_the_walk_reaches_every_command_and_sub_subcommand() -> None:
    paths = {path for path, _ in PARSERS}
    for name in COMMANDS:
        assert f"qrbp {name}" in paths
    for nested in ("qrbp bench characterize", "qrbp bench fixture", "qrbp bench tare",
                   "qrbp log export"):  # fmt: skip
        assert nested in paths


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_no_canonical_option_uses_a_retired_spelling(
    path: str, parser: argparse.ArgumentParser
) -> None:
    for action in options_of(parser):
        if is_deprecated(action):
            # a retired spelling is hidden and stands for a canonical option of the same parser
            assert action.help == argparse.SUPPRESS, (path, action.option_strings)
            assert action.canonical in parser._actions, (path, action.option_strings)
            assert not set(action.option_strings) & set(action.canonical.option_strings)
            continue
        retired = set(action.option_strings) & set(RETIRED)
        assert not retired, f"{path}: {sorted(retired)} is a retired spelling"


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_each_concept_has_exactly_one_spelling(path: str, parser: argparse.ArgumentParser) -> None:
    canonical = [a for a in options_of(parser) if not is_deprecated(a)]
    spellings = {s for a in canonical for s in a.option_strings}
    for synonyms in SYNONYMS:
        assert len(spellings & synonyms) <= 1, f"{path}: {sorted(spellings & synonyms)}"
    dests = [a.dest for a in canonical]
    assert len(dests) == len(set(dests)), f"{path}: two options write {dests}"


def test_a_concept_is_spelt_the_same_in_every_command() -> None:
    spelling_of: dict[str, set[str]] = {}
    for _path, parser in PARSERS:
        for action in options_of(parser):
            if not is_deprecated(action):
                spelling_of.setdefault(action.dest, set()).update(action.option_strings)
    drift = {dest: s for dest, s in spelling_of.items() if len(s) > 1}
    assert not drift, drift
    assert spelling_of["connect"] == {"--connect"} and spelling_of["rate_hz"] == {"--rate-hz"}
    assert spelling_of["calibration"] == {"--calibration"}


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_every_option_has_help_with_its_true_default(
    path: str, parser: argparse.ArgumentParser
) -> None:
    formatter = parser._get_formatter()
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or is_deprecated(action):
            continue
        name = action.option_strings or [action.dest]
        assert action.help and action.help.strip(), f"{path} {name[0]}: no help"
        if shows_default(action):
            text = formatter._expand_help(action)
            assert f"default: {action.default}" in text, f"{path} {name[0]}: {text!r}"


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_help_and_examples_use_canonical_spellings_and_repository_paths(
    path: str, parser: argparse.ArgumentParser
) -> None:
    text = parser.format_help()
    assert not RETIRED_WORD.search(text), f"{path}: {RETIRED_WORD.search(text)}"
    assert "../" not in text and "~/" not in text, path


def test_calibration_option_on_the_commands_that_fly() -> None:
    for path in ("qrbp fly", "qrbp simulate", "qrbp gcs", "qrbp bench fixture"):
        parser = dict(PARSERS)[path]
        args = parser.parse_args(["pendulum-sine"] if "fixture" in path else [])
        assert args.calibration is None
        args = parser.parse_args([*(["pendulum-sine"] if "fixture" in path else []),
                                  "--calibration", "calib_data/default.json"])  # fmt: skip
        assert str(args.calibration) == "calib_data/default.json"


def parse(path: str, argv: list[str]) -> argparse.Namespace:
    return dict(PARSERS)[path].parse_args(argv)


@pytest.mark.parametrize(
    ("path", "old", "new"),
    [
        ("qrbp fly", ["--rate", "50"], ["--rate-hz", "50"]),
        ("qrbp simulate", ["--rate", "200"], ["--rate-hz", "200"]),
        ("qrbp gcs", ["--rate", "50"], ["--rate-hz", "50"]),
        ("qrbp bench fixture", ["step-roll", "--sim"], ["step-roll", "--connect", "sim:"]),
        ("qrbp bench fixture", ["step-roll", "--rate", "200"], ["step-roll", "--rate-hz", "200"]),
        ("qrbp bench characterize", ["--sim", "--fast"], ["--connect", "sim:", "--fast"]),
        ("qrbp bench thrust", ["--tick", "0.05"], ["--rate-hz", "20"]),
        ("qrbp bench tare", ["--sim"], ["--can", "sim:"]),
        ("qrbp bench calibrate", ["r1-thrust", "--masses", "0,1", "--sim"],
         ["r1-thrust", "--masses", "0,1", "--can", "sim:"]),
        ("qrbp sim", ["--url", "udpin:127.0.0.1:0", "--url", "tcpin:127.0.0.1:0"],
         ["--connect", "udpin:127.0.0.1:0", "--connect", "tcpin:127.0.0.1:0"]),
        ("qrbp sim", ["--speed", "3"], ["--sim-speed", "3"]),
    ],
)  # fmt: skip
def test_a_retired_spelling_has_the_same_effect_and_one_note(
    capsys: pytest.CaptureFixture[str], path: str, old: list[str], new: list[str]
) -> None:
    with_new = parse(path, new)
    assert capsys.readouterr().err == ""
    with_old = parse(path, old)
    err = capsys.readouterr().err
    assert vars(with_old) == vars(with_new)
    flag = next(a for a in old if a in RETIRED)
    replacement = (
        "--can sim:" if path in ("qrbp bench tare", "qrbp bench calibrate") else RETIRED[flag]
    )
    assert err == f"qrbp: note: {flag} is deprecated; use {replacement}\n"


def test_a_retired_spelling_refuses_a_bad_value_as_the_new_one_does(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for argv in (["--rate", "fast"], ["--rate-hz", "fast"]):
        with pytest.raises(SystemExit) as exc:
            parse("qrbp fly", argv)
        assert exc.value.code == 2
        assert "--rate-hz fast: expected a finite number > 0 Hz" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        parse("qrbp bench thrust", ["--tick", "0"])
    assert exc.value.code == 2
    assert "--tick '0': expected a positive period in seconds" in capsys.readouterr().err


def test_the_note_is_printed_by_the_command_a_user_runs() -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "qrbp", "bench", "dry-run", "thrust", "--rig", "thesis-lever",
         "--json", "--rate", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    # dry-run has no loop rate: --rate is an unknown option there, not silently --rate-hz
    assert proc.returncode == 2 and "unrecognized arguments: --rate" in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "qrbp", "sim", "--url", "udpin:127.0.0.1:0", "--duration", "0.1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines()[0] == "qrbp: note: --url is deprecated; use --connect"
