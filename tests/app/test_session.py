"""One command's budget and signals, outputs refused before work, bugs reported in one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.app.cli import main
from planner.app.cli.common import check_writable, check_writable_folder
from planner.app.cli.session import StopOnSignal, command_deadline, process_age_s
from planner.core.budget import Deadline
from planner.core.pathcheck import check_path
from planner.files.errors import InputError
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[2]
ROOM = str(REPO / "problems" / "room_motion.json")
IRIS = str(REPO / "problems" / "iris_like.json")
#: Hang guard of the subprocess tests (seconds): far above what a working stop takes.
HANG_GUARD_S = 120.0


def test_process_age_counts_from_process_start() -> None:
    age = process_age_s()
    assert 0.0 < age < 24 * 3600  # this test process started before the test


def test_command_deadline_counts_the_interpreter_start() -> None:
    assert command_deadline(None).remaining() == float("inf")
    limit = 3600.0  # far longer than this test process has lived
    age_before = process_age_s()
    d = command_deadline(limit, reserve_s=1.0)
    age_after = process_age_s()
    # /proc counts in clock ticks (10 ms)
    assert limit - 1.0 - age_after - 0.05 <= d.remaining() <= limit - 1.0 - age_before + 0.05


@pytest.mark.parametrize(("path", "why"), [
    ("/proc/planner-test/out.json", "cannot write in /proc"),
    ("{tmp}/afile/out.json", "is not a folder"),
    ("{tmp}", "is a folder, not a file"),
])
def test_unwritable_outputs_are_refused(tmp_path: Path, path: str, why: str) -> None:
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match=why):
        check_writable(path.format(tmp=tmp_path), "-o")


def test_writable_outputs_pass_and_nothing_is_created(tmp_path: Path) -> None:
    check_writable(tmp_path / "new" / "deeper" / "out.json", "-o")
    check_writable_folder(tmp_path / "results", "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_plan_refuses_an_unwritable_output_before_planning(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.app.cli.plan as plan_cmd

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("planned before refusing the output")

    monkeypatch.setattr(plan_cmd, "plan", never)
    (tmp_path / "afile").write_text("x")
    assert main(["plan", ROOM, "-o", str(tmp_path / "afile" / "p.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "-o" in err[0] and "not a folder" in err[0]


def test_an_internal_error_is_one_line_with_exit_1(monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    import planner.app.cli.plan as plan_cmd

    def broken(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(plan_cmd, "plan", broken)
    assert main(["plan", ROOM]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["planner plan: internal error: ZeroDivisionError: boom (please report this; -vv shows the "
                   "traceback)"]
    assert main(["-vv", "plan", ROOM]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_first_signal_cancels_the_deadline_and_sets_the_exit_status() -> None:
    deadline = Deadline()
    with StopOnSignal(deadline) as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # let the handler run
        assert deadline.expired() and stop.signum == signal.SIGTERM
    assert stop.exit_status == 143
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored


@pytest.mark.slow
def test_sigint_writes_the_best_path_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "iris.json"
    proc = subprocess.Popen([sys.executable, "-m", "planner", "plan", IRIS, "--time-limit", "60", "-o", str(out)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # the interpreter is up and planning
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130, err
    data = json.loads(out.read_text())
    assert data["status"] == "interrupted"
    problem = load_problem(IRIS)
    report = check_path(problem, read_path(out, problem.arm.n_joints))
    assert report.valid and report.coverage > 0.0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left
