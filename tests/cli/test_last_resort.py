"""The last resort: an unexpected error (a bug) is one line on stderr plus a crash report whose
path is printed, exit 1, and the process never hangs on a thread left behind. Real ``qrbp``
processes (``python -m qrbp``'s entry point); the bug is injected by replacing a command's
function before the entry point runs.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

TIMEOUT_S = 90.0
DATA = Path(__file__).resolve().parents[1] / "data"
LOG = str(DATA / "ulog" / "sample_log_small.ulg")
REPO = Path(__file__).resolve().parents[2]


def run(
    script: str, argv: list[str], tmp_path: Path, prefix: tuple[str, ...] = ()
) -> subprocess.CompletedProcess[str]:
    """``script`` (which may break a command), then the ``qrbp`` entry point with ``argv``."""
    code = f"import sys\nsys.argv = ['qrbp', *{argv!r}]\n{script}\nfrom qrbp.cli import entry\nentry()\n"
    env = {**os.environ, "QRBP_CRASH_DIR": str(tmp_path / "crashes")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return subprocess.run(
        [*prefix, sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        cwd=tmp_path,
        env=env,
    )


BUG = """
import qrbp.commands.log as log_command
def broken(args):
    {body}
log_command.run_info = broken
"""


def report_of(proc: subprocess.CompletedProcess[str]) -> str:
    line = proc.stderr.strip().splitlines()[0]
    assert "; report: " in line, proc.stderr
    path = Path(line.split("; report: ", 1)[1])
    assert path.is_file()
    return path.read_text()


def test_an_unexpected_error_is_one_line_and_a_crash_report(tmp_path: Path) -> None:
    body = "raise RuntimeError('the index is 7 but the table has 3 rows')"
    proc = run(BUG.format(body=body), ["log", "info", LOG], tmp_path)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(
        "qrbp: internal error (RuntimeError: the index is 7 but the table has 3 rows); report: "
    )
    assert "Traceback" not in proc.stderr
    report = report_of(proc)
    assert "Traceback (most recent call last)" in report and "in broken" in report
    assert f"argv: ['qrbp', 'log', 'info', {LOG!r}]" in report
    assert "qrbp 0.1.0" in report and f"python {sys.version.split()[0]}" in report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crashes"]


def test_a_thread_left_running_by_an_error_does_not_hold_the_process(tmp_path: Path) -> None:
    body = (
        "import threading\n"
        "    threading.Thread(target=threading.Event().wait, name='stuck-worker').start()\n"
        "    raise KeyError('tick')"
    )
    proc = run(BUG.format(body=body), ["log", "info", LOG], tmp_path)  # TimeoutExpired = hang
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith("qrbp: internal error (KeyError: 'tick'); report: ")
    assert lines[1] == "qrbp: leaving with thread(s) still running: stuck-worker"
    assert len(lines) == 2


def test_an_error_on_a_background_thread_is_reported_too(tmp_path: Path) -> None:
    body = (
        "import threading\n"
        "    def work():\n"
        "        raise ValueError('bad sample')\n"
        "    t = threading.Thread(target=work, name='recorder')\n"
        "    t.start(); t.join()\n"
        "    return 0"
    )
    proc = run(BUG.format(body=body), ["log", "info", LOG], tmp_path)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(
        "qrbp: internal error in thread recorder (ValueError: bad sample); report: "
    )
    assert "in work" in report_of(proc)


def test_a_user_error_writes_no_crash_report(tmp_path: Path) -> None:
    proc = run("", ["simulate", "--seed", "-1"], tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "qrbp simulate: error: --seed -1: expected an integer 0..4294967295\n"
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def busy_port() -> Iterator[int]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_gcs_with_a_port_out_of_range_ends_at_once(tmp_path: Path) -> None:
    proc = run("", ["gcs", "--port", "99999", "--exit-after", "3"], tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == (
        "qrbp gcs: error: --port 99999: expected 1..65535 (or 0: any free port)\n"
    )
    assert proc.stdout == ""


def test_sim_with_its_load_cell_port_in_use_ends_at_once(tmp_path: Path, busy_port: int) -> None:
    url = f"socketcand:127.0.0.1:{busy_port}"
    proc = run("", ["sim", "--stand", "thrust", "--can", url, "--duration", "30"], tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"qrbp sim: error: --can {url}: cannot serve on 127.0.0.1:")


def _without_sys_nice() -> tuple[str, ...]:
    """A prefix under which SCHED_FIFO is refused: root drops CAP_SYS_NICE with setpriv."""
    if os.geteuid() != 0:
        return ()
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: real-time priority cannot be refused")
    return (setpriv, "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice")


def test_a_refused_real_time_priority_is_said_on_the_console(tmp_path: Path) -> None:
    argv = ["fly", "--arm", "--lockstep", "--realtime-priority", "50", "--json"]
    proc = run("", argv, tmp_path, prefix=_without_sys_nice())
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [line for line in proc.stderr.splitlines() if "warning" in line]
    assert warnings == [
        "qrbp fly: warning: real-time priority 50 refused: [Errno 1] Operation not permitted; "
        "flying at normal priority"
    ]
