"""``planner smooth``: ``--time-limit`` is the whole command's deadline, and Ctrl-C keeps the best path.

The smoother itself is exercised in ``tests/post``; here the command is called in-process with a
real path from RRT-Connect (iteration budget), and its output is re-checked with the checker.
"""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from planner.app.cli import main
from planner.app.cli.session import SIGNAL_EXIT_BASE
from planner.core.pathcheck import check_path
from planner.motion.connect import ConnectOptions, plan_connect
from planner.post import smoothing


@pytest.fixture(scope="module")
def raw_path(room_motion) -> np.ndarray:
    res = plan_connect(room_motion, ConnectOptions(max_iterations=5000, max_time_s=60.0), np.random.default_rng(4))
    assert res.solved
    return res.path


def _spy_on_smooth(monkeypatch, before=None) -> list:
    """Record the deadline every ``smooth`` call gets (and call ``before(deadline)`` first)."""
    deadlines = []
    real = smoothing.smooth

    def spy(problem, path, options=None, rng=None, deadline=None):
        deadlines.append(deadline)
        if before is not None:
            before(deadline)
        return real(problem, path, options, rng, deadline=deadline)

    monkeypatch.setattr(smoothing, "smooth", spy)
    return deadlines


def _smooth(problems_dir, src, out, *extra) -> int:
    return main(["smooth", str(problems_dir / "room_motion.json"), str(src), "-o", str(out), *extra])


def test_time_limit_is_the_commands_deadline(tmp_path, problems_dir, raw_path, monkeypatch):
    src, out = tmp_path / "raw.npy", tmp_path / "out.json"
    np.save(src, raw_path)
    deadlines = _spy_on_smooth(monkeypatch)
    assert _smooth(problems_dir, src, out, "--method", "shortcut", "--time-limit", "2.5") == 0
    # counted from process start (pytest has run for a while), minus the path file's reserve
    assert deadlines[0].remaining() < 2.5
    assert _smooth(problems_dir, src, out, "--method", "shortcut") == 0
    assert deadlines[1].remaining() == float("inf")  # no limit: the smoother's own counts and cap


def test_sigint_writes_the_best_path_so_far_and_exits_130(tmp_path, problems_dir, room_motion, raw_path,
                                                         monkeypatch, capfd):
    src, out = tmp_path / "raw.npy", tmp_path / "out.json"
    np.save(src, raw_path)

    def interrupt(deadline):
        os.kill(os.getpid(), signal.SIGINT)  # the command's handler cancels the deadline
        assert deadline.expired()

    _spy_on_smooth(monkeypatch, before=interrupt)
    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN in a background job
    assert _smooth(problems_dir, src, out, "--method", "all") == SIGNAL_EXIT_BASE + signal.SIGINT
    data = json.loads(out.read_text())
    assert data["status"] == "interrupted"
    rep = check_path(room_motion, np.array(data["configs"]))
    assert rep.valid and rep.goal_reached
    assert rep.cost == pytest.approx(data["cost"]) and rep.cost <= data["raw_cost"] + 1e-9
    assert "stopping" in capfd.readouterr().err
    assert signal.getsignal(signal.SIGINT) is before  # the handler is restored


def test_a_bad_time_limit_is_refused(tmp_path, problems_dir, raw_path, capsys):
    src, out = tmp_path / "raw.npy", tmp_path / "out.json"
    np.save(src, raw_path)
    assert _smooth(problems_dir, src, out, "--time-limit", "-1") == 2
    err = capsys.readouterr().err
    assert "--time-limit" in err and err.count("\n") == 1
    assert not out.exists()
