"""Experiments: grids of settings, runs re-checked by the checker, summaries, output files.

A fake planner with known outcomes checks the bookkeeping exactly; the real registry planner
on a small iteration budget checks the plumbing end to end (workers 1 and 2 agree).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from planner.app import experiments as ex
from planner.app import records as rec
from planner.app.runners import Stop
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem

#: An empty world in which the straight motion from the start to the goal is free.
OPEN_MOTION = {"name": "open", "world": {"bounds": [-250, -250, 250, 250], "obstacles": []},
               "start": [0, 0, 0, 0], "goal": {"config": [1.0, 0.5, 0.3, 0.2]}}
#: Two points: the start sees the first one, nothing near the start sees the second.
OPEN_POINTS = {"name": "points", "world": {"bounds": [-250, -250, 250, 250], "obstacles": []},
               "start": [0, 0, 0, 0], "inspection": {"points": [[240, 0], [-240, 0]]}}
MID = [0.5, 0.2, 0.1, 0.1]


def fake_planner(problem: Problem, kind: str, options: dict[str, Any], seed: int) -> PlanResult:
    """Known outcomes by ``seed % 4``: 0, 1 solve; 2 times out; 3 claims a path that misses the goal."""
    start = problem.start
    end = problem.goal.config if problem.goal is not None else start
    case = seed % 4
    if case == 2:
        path, status = np.zeros((0, 4)), Status.TIMEOUT
    elif case == 3:
        path, status = np.array([start, MID]), Status.SOLVED
    else:
        path = np.array([start, end]) if case == 0 else np.array([start, MID, end])
        status = Status.SOLVED
    scale = 2.0 if options.get("goal_bias") == 0.2 else 1.0
    return PlanResult(path=path, status=status, cost=-1.0, iterations=seed, time_s=scale * 0.1 * (seed + 1),
                      tree_size=seed + 1, reason="fake", planner=kind, options=dict(options))


@pytest.fixture()
def open_files(tmp_path: Path) -> tuple[str, str]:
    motion, points = tmp_path / "open.json", tmp_path / "points.json"
    write_json_atomic(motion, OPEN_MOTION)
    write_json_atomic(points, OPEN_POINTS)
    return str(motion), str(points)


# ---------------------------------------------------------------------- grid
def test_grid_varies_only_the_options_a_planner_accepts() -> None:
    accepts = {"rrt-connect": {"step"}, "rrt": {"step", "extend", "goal_bias"}}
    grid = ex.make_grid(["rrt-connect", "rrt"], {"extend": ["e1", "e2"], "goal_bias": [0.05, 0.2]},
                        accepts.__getitem__)
    assert [s.label for s in grid] == [
        "rrt-connect",
        "rrt,extend=e1,goal_bias=0.05", "rrt,extend=e1,goal_bias=0.2",
        "rrt,extend=e2,goal_bias=0.05", "rrt,extend=e2,goal_bias=0.2",
    ]
    assert ex.Setting("rrt", (("b", 1), ("a", 2))) == ex.Setting("rrt", (("a", 2), ("b", 1)))
    assert ex.slugify("ompl:RRT,goal_bias=0.05") == "ompl-RRT,goal_bias=0.05"
    assert grid[1].options_with({"max_iterations": 5, "extend": "e2"}) == {
        "max_iterations": 5, "extend": "e1", "goal_bias": 0.05}


# ---------------------------------------------------------------------- runs and summaries
def test_records_come_from_the_checker(open_files: tuple[str, str]) -> None:
    motion_file, _ = open_files
    specs = ex.make_specs([motion_file], [ex.Setting("fake")], range(8), {"max_iterations": 10})
    records = ex.run_experiments(specs, workers=1, planner_fn=fake_planner)
    assert [r["seed"] for r in records] == list(range(8))
    problem = load_problem(motion_file)
    for r in records:
        case = r["seed"] % 4
        assert r["success"] is (case in (0, 1))
        assert r["agrees"] is (case != 3)
        assert r["options"] == {"max_iterations": 10}
        if case == 2:
            assert r["cost"] is None and r["valid"] is False and r["check_problem"] == "no path"
        else:
            path = fake_planner(problem, "fake", {}, r["seed"]).path
            assert r["cost"] == pytest.approx(check_path(problem, path).cost)  # not the planner's -1
            assert r["goal_reached"] is (case != 3)
    (summary,) = ex.summarise(records)
    assert (summary.runs, summary.successes, summary.disagreements) == (8, 4, 2)
    times = [0.1 * (s + 1) for s in range(8)]
    assert summary.time.mean == pytest.approx(np.mean(times))
    assert summary.time.sd == pytest.approx(np.std(times, ddof=1))
    assert summary.time.median == pytest.approx(np.median(times))
    ok_times = [times[s] for s in (0, 1, 4, 5)]
    assert summary.time_solved.median == pytest.approx(np.median(ok_times))
    direct = check_path(problem, np.array([problem.start, problem.goal.config])).cost
    via_mid = check_path(problem, np.array([problem.start, MID, problem.goal.config])).cost
    assert summary.cost.mean == pytest.approx((direct + via_mid) / 2)
    assert summary.cost.median == pytest.approx((direct + via_mid) / 2)
    text = summary.text()
    assert "4/8 = 50.0 %" in text and "seeds 0..7" in text and "disagreements  2" in text


def test_coverage_target_decides_inspection_success(open_files: tuple[str, str]) -> None:
    _, points_file = open_files
    settings = [ex.Setting("fake", (("coverage", 0.5),)), ex.Setting("fake", (("coverage", 1.0),)),
                ex.Setting("fake")]
    records = ex.run_experiments(ex.make_specs([points_file], settings, [0]), workers=1,
                                 planner_fn=fake_planner)
    assert [r["coverage"] for r in records] == [0.5, 0.5, 0.5]
    assert [r["target_coverage"] for r in records] == [0.5, 1.0, 1.0]  # the problem's default is 1
    assert [r["success"] for r in records] == [True, False, False]


def test_curves_from_known_records() -> None:
    runs = [{"time_s": t, "success": ok, "cost": c}
            for t, ok, c in [(0.1, True, 10.0), (0.2, True, 30.0), (0.4, False, None),
                             (0.3, True, 20.0)]]
    times = np.array([0.05, 0.1, 0.25, 1.0])
    np.testing.assert_allclose(ex.success_curve(runs, times), [0.0, 0.25, 0.5, 0.75])
    med, lo, hi = ex.cost_curve(runs, times)
    assert math.isnan(med[0]) and med[1] == 10.0 and med[2] == 20.0 and med[3] == 20.0
    assert lo[3] == 15.0 and hi[3] == 25.0
    t, c = ex.scatter(runs)
    assert t.tolist() == [0.1, 0.2, 0.3] and c.tolist() == [10.0, 30.0, 20.0]
    grid = ex.time_grid(runs)
    assert grid[0] < 0.1 and grid[-1] > 0.4 and np.all(np.diff(grid) > 0)
    stats = ex.Stats.of([])
    assert stats.n == 0 and math.isnan(stats.median) and stats.text(2) == "-"
    assert ex.Stats.of([3.0]).sd == 0.0


@pytest.mark.slow
def test_write_outputs(tmp_path: Path, open_files: tuple[str, str]) -> None:
    motion_file, points_file = open_files
    settings = [ex.Setting("fake", (("goal_bias", 0.05),)), ex.Setting("fake", (("goal_bias", 0.2),))]
    records = ex.run_experiments(ex.make_specs([motion_file, points_file], settings, range(4)),
                                 workers=1, planner_fn=fake_planner)
    out = tmp_path / "out"
    written = ex.write_outputs(out, records, plots=False)
    assert ex.read_records(out / "runs.jsonl") == json.loads(json.dumps(records))
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([
        "runs.jsonl", "summary.txt",
        "open_fake,goal_bias=0.05_summary.txt", "open_fake,goal_bias=0.2_summary.txt",
        "points_fake,goal_bias=0.05_summary.txt", "points_fake,goal_bias=0.2_summary.txt",
    ])
    assert sorted(p.name for p in written) == names
    table = (out / "summary.txt").read_text().splitlines()
    assert len(table) == 2 + 4 and "2/4" in table[2]
    # plots: three per problem, valid PNG files (also when no run of a problem succeeded)
    plotted = ex.write_outputs(tmp_path / "plots", [r for r in records if r["problem"] == "points"])
    pngs = sorted(p.name for p in plotted if p.suffix == ".png")
    assert pngs == ["points_cost_vs_time.png", "points_success_vs_time.png",
                    "points_time_vs_cost.png"]
    assert not any(r["success"] for r in records if r["problem"] == "points")
    for name in pngs:
        with Image.open(tmp_path / "plots" / name) as im:
            assert im.format == "PNG"


# ---------------------------------------------------------------------- the real planner
@pytest.mark.slow
def test_real_planner_same_records_with_one_or_two_workers(room_motion: Problem) -> None:
    problem_file = str(Path(room_motion.source))
    settings = [ex.Setting("rrt-connect"), ex.Setting("rrt", (("goal_bias", 0.2),))]
    specs = ex.make_specs([problem_file], settings, range(3),
                          {"max_iterations": 300, "max_time_s": 60.0})
    one = ex.run_experiments(specs, workers=1)
    two = ex.run_experiments(specs, workers=2)
    assert [rec.comparable(r) for r in one] == [rec.comparable(r) for r in two]
    assert len({r["worker"] for r in two}) >= 1 and all(r["worker"].startswith("local:") for r in two)
    # RRT-Connect solves the room within 300 iterations for these seeds; every success is checked
    assert all(r["success"] for r in one if r["planner"] == "rrt-connect")
    for r in one:
        assert r["agrees"], r
        if r["success"]:
            assert r["valid"] and r["goal_reached"] and r["cost"] > 0


# ---------------------------------------------------------------------- streaming, resuming, errors
def raising_planner(problem: Problem, kind: str, options: dict[str, Any], seed: int) -> PlanResult:
    """:func:`fake_planner`, except that seed 2 raises (a planner bug)."""
    if seed == 2:
        raise RuntimeError("planner bug")
    return fake_planner(problem, kind, options, seed)


def test_a_raising_run_is_recorded_as_error(open_files: tuple[str, str], tmp_path: Path) -> None:
    motion_file, _ = open_files
    specs = ex.make_specs([motion_file], [ex.Setting("fake")], range(4))
    records = ex.run_experiments(specs, workers=1, planner_fn=raising_planner, out_dir=tmp_path / "o")
    assert [r["seed"] for r in records] == [0, 1, 2, 3]
    err = records[2]
    assert err["status"] == "error" and err["reason"] == "RuntimeError: planner bug" and not err["success"]
    assert ex.read_records(tmp_path / "o" / "runs.jsonl") == records
    (summary,) = ex.summarise(records)
    assert summary.errors == 1 and summary.time.n == 3 and "errors         1" in summary.text()
    # a second call re-runs only the error (now with a planner that works) and appends it
    again = ex.run_experiments(specs, workers=1, planner_fn=fake_planner, out_dir=tmp_path / "o")
    assert again[2]["status"] == "timeout" and again[:2] == records[:2]
    assert len(ex.read_records(tmp_path / "o" / "runs.jsonl")) == 5


def test_stop_keeps_finished_runs_and_resume_runs_only_the_rest(open_files: tuple[str, str],
                                                                 tmp_path: Path) -> None:
    motion_file, points_file = open_files
    specs = ex.make_specs([motion_file, points_file], [ex.Setting("fake")], range(5))
    out = tmp_path / "o"
    stop = Stop()
    seen: list[ex.GridProgress] = []

    def progress(state: ex.GridProgress) -> None:
        seen.append(state)
        if state.done == 4:
            stop.request()  # as the first Ctrl-C does

    first = ex.run_experiments(specs, workers=1, planner_fn=fake_planner, out_dir=out, stop=stop,
                               progress=progress)
    assert len(first) == 4 and seen[-1].done == 4 and seen[-1].total == 10
    states: list[ex.GridProgress] = []
    second = ex.run_experiments(specs, workers=1, planner_fn=fake_planner, out_dir=out, progress=states.append)
    assert states[0].skipped == 4 and states[-1].done == 6 and states[-1].total == 6
    lines = ex.read_records(out / "runs.jsonl")
    assert len(lines) == 10 and len({rec.run_key(r) for r in lines}) == 10  # nothing ran twice
    full = ex.run_experiments(specs, workers=1, planner_fn=fake_planner)
    assert [rec.comparable(r) for r in second] == [rec.comparable(r) for r in full]


def test_resume_refuses_a_log_of_other_options(open_files: tuple[str, str], tmp_path: Path) -> None:
    motion_file, _ = open_files
    out = tmp_path / "o"
    ex.run_experiments(ex.make_specs([motion_file], [ex.Setting("fake")], range(2), {"max_iterations": 5}),
                       workers=1, planner_fn=fake_planner, out_dir=out)
    other = ex.make_specs([motion_file], [ex.Setting("fake")], range(2), {"max_iterations": 6})
    with pytest.raises(ValueError, match="another options"):
        ex.run_experiments(other, workers=1, planner_fn=fake_planner, out_dir=out)


def test_an_unfinished_last_line_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "runs.jsonl"
    path.write_text('{"a": 1}\n{"a": 2')  # a writer killed mid-line
    with rec.RecordLog(path) as log:
        assert log.existing() == [{"a": 1}]
        log.append({"a": 3})
    assert ex.read_records(path) == [{"a": 1}, {"a": 3}]


def test_comparable_drops_timing_place_and_progress_times() -> None:
    r = {"seed": 1, "time_s": 0.5, "cpu_s": 0.4, "worker": "local:1", "host": "h", "cost": 2.0,
         "progress": [[0.1, 0.5, 10.0], [0.3, 1.0, 12.0]]}
    assert rec.comparable(r) == {"seed": 1, "cost": 2.0, "progress": [[0.5, 10.0], [1.0, 12.0]]}


def test_progress_curves_from_known_logs() -> None:
    runs = [{"time_s": 3.0, "progress": [[1.0, 0.5, 100.0], [2.0, 1.0, 80.0]]},
            {"time_s": 3.0, "progress": [[0.5, 0.25, 50.0]]},
            {"time_s": 3.0, "progress": [[2.5, 0.75, 60.0]]}]
    assert ex.has_progress(runs) and not ex.has_progress([{"progress": [[0.1, None, 3.0]]}])
    times = np.array([0.0, 1.0, 2.0, 3.0])
    cov, cost = ex.progress_values(runs, times)
    np.testing.assert_allclose(cov, [[0, 0.5, 1.0, 1.0], [0, 0.25, 0.25, 0.25], [0, 0, 0, 0.75]])
    assert np.isnan(cost[0, 0]) and cost[0, 2] == 80.0 and cost[2, 3] == 60.0
    (cmed, clo, chi), (kmed, _, _) = ex.progress_curves(runs, times)
    np.testing.assert_allclose(cmed, [0.0, 0.25, 0.25, 0.75])
    assert clo[3] == 0.5 and chi[3] == pytest.approx(0.875)
    assert np.isnan(kmed[0]) and kmed[1] == 75.0 and kmed[3] == 60.0  # runs without a path are left out


def _table(text: str) -> list[dict[str, str]]:
    """The rows of a :func:`ex.summary_table` by column heading (cells are 2+ spaces apart)."""
    lines = text.splitlines()
    head = re.split(r"\s{2,}", lines[0].strip())
    rows = [re.split(r"\s{2,}", line.strip()) for line in lines[2:]]
    assert all(len(r) == len(head) for r in rows)
    return [dict(zip(head, r)) for r in rows]


def _record(setting: str, seed: int, time_s: float, **extra: Any) -> dict[str, Any]:
    return {"problem": "p", "problem_file": "p.json", "setting": setting, "seed": seed, "options": {},
            "time_s": time_s, "success": True, "cost": 1.0, "agrees": True, "cpu_s": time_s / 2, **extra}


def test_summary_table_ratio_to_a_baseline() -> None:
    runs = [_record(s, k, t) for s, ts in (("a", [1.0, 2.0, 3.0]), ("b", [4.0, 4.0, 5.0]))
            for k, t in enumerate(ts)]
    runs[1]["agrees"] = False
    a, b = _table(ex.summary_table(ex.summarise(runs), baseline="a"))
    assert (a["t/a"], b["t/a"]) == ("1.00", "2.00")
    assert (a["median cpu [s]"], b["median cpu [s]"]) == ("1.000", "2.000")
    assert (a["max t [s]"], b["max t [s]"]) == ("3.000", "5.000")
    assert (a["disagree"], b["disagree"]) == ("1", "0")
    assert "median 1st [s]" not in a  # no run records a first solution: no such column
    assert "t/a" not in _table(ex.summary_table(ex.summarise(runs)))[0]


def test_summary_table_first_solution_and_coverage_at_times() -> None:
    logs = ([[0.5, 0.4, 90.0], [1.5, 1.0, 80.0]], [[1.0, 0.6, 70.0]], [[2.5, 1.0, 60.0]])
    tour = [_record("tour", k, 3.0, first_solution_s=first, progress=log_)
            for k, (first, log_) in enumerate(zip([1.5, 1.0, 2.5], logs))]
    rrt = [_record("rrt", k, t, coverage=1.0) for k, t in enumerate([0.8, 1.2, 2.0])]
    rrt[2]["success"] = False
    summaries = ex.summarise(tour + rrt, coverage_at=[1.0, 2.0])
    t, r = _table(ex.summary_table(summaries))
    assert (t["median 1st [s]"], t["max 1st [s]"]) == ("1.500", "2.500")
    assert (r["median 1st [s]"], r["max 1st [s]"]) == ("1.000", "1.200")  # planning time of the solved runs
    # coverage of the best path so far: tour (0.4, 0.6, 0) at 1 s, (1, 0.6, 0) at 2 s; rrt final
    # coverage from its planning time on: (1, 0, 0) at 1 s, (1, 1, 1) at 2 s
    assert (t["cov@1s"], t["cov@2s"], r["cov@1s"], r["cov@2s"]) == ("0.40", "0.60", "0.00", "1.00")
    assert summaries[0].coverage_at == ((1.0, 0.4), (2.0, 0.6))
    assert "first path [s]" in summaries[0].text() and "coverage@2s  median 0.600" in summaries[0].text()


def test_combine_specs_drops_shared_runs_and_renumbers(open_files: tuple[str, str]) -> None:
    motion_file, _ = open_files
    base, other = ex.Setting("fake"), ex.Setting("fake", (("goal_bias", 0.2),))
    main = ex.make_specs([motion_file], [base], range(3), {"max_iterations": 5})
    ablation = ex.make_specs([motion_file], [base, other], range(2), {"max_iterations": 5})
    specs = ex.combine_specs(main, ablation)
    assert [(s.setting.label, s.seed) for s in specs] == [
        ("fake", 0), ("fake", 1), ("fake", 2), ("fake,goal_bias=0.2", 0), ("fake,goal_bias=0.2", 1)]
    assert [s.index for s in specs] == list(range(5))
    records = ex.run_experiments(specs, workers=1, planner_fn=fake_planner)
    assert [r["index"] for r in records] == list(range(5))
    with pytest.raises(ValueError, match="another budget"):
        ex.combine_specs(main, ex.make_specs([motion_file], [base], [0], {"max_iterations": 6}))


# ---------------------------------------------------------------------- the CLI
def test_cli_bench(tmp_path: Path, capsys: pytest.CaptureFixture[str], room_motion: Problem) -> None:
    pytest.importorskip("planner.app.registry")
    from planner.app.cli import main

    out = tmp_path / "bench"
    code = main(["bench", str(room_motion.source), "--planner", "rrt-connect", "--planner", "rrt",
                 "--goal-bias", "0.05", "0.2", "--seeds", "2", "--max-iterations", "50",
                 "--workers", "1", "--no-plots", "--out", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    assert "3 setting(s) x 2 seed(s) = 6 runs" in captured.err
    assert "room_motion  rrt,goal_bias=0.2" in captured.out
    records = ex.read_records(out / "runs.jsonl")
    assert [(r["setting"], r["seed"]) for r in records] == [
        (s, seed) for s in ("rrt-connect", "rrt,goal_bias=0.05", "rrt,goal_bias=0.2")
        for seed in (0, 1)]
    assert all(r["options"]["max_iterations"] == 50 and r["iterations"] <= 50 for r in records)
    assert (out / "room_motion_rrt,goal_bias=0.2_summary.txt").is_file()
    assert not list(out.glob("*.png"))


@pytest.mark.parametrize(("extra", "message"), [
    (["--option", "goal_bais=0.1"], "goal_bais: no planner among rrt has this option"),
    (["--option", "nonsense"], "--option: expected NAME=V1"),
    (["--goal-bias", "1.5"], "goal_bias"),
    (["--seeds", "0"], "--seeds: must be >= 1"),
])
def test_cli_bench_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             room_motion: Problem, extra: list[str], message: str) -> None:
    pytest.importorskip("planner.app.registry")
    from planner.app.cli import main

    code = main(["bench", str(room_motion.source), "--planner", "rrt", "--out", str(tmp_path / "o"),
                 *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_bench_refuses_two_problems_with_one_name(tmp_path: Path, capsys, room_motion) -> None:
    from planner.app.cli import main

    copy = tmp_path / "other.json"
    copy.write_text(Path(room_motion.source).read_text())  # same "name" field inside
    code = main(["bench", str(room_motion.source), str(copy), "--out", str(tmp_path / "o")])
    assert code == 2 and "same name 'room_motion'" in capsys.readouterr().err


def test_cli_bench_out_must_be_a_folder(tmp_path: Path, capsys, room_motion) -> None:
    from planner.app.cli import main

    not_a_dir = tmp_path / "file.txt"
    not_a_dir.write_text("keep me")
    code = main(["bench", str(room_motion.source), "--out", str(not_a_dir)])
    assert code == 2 and "is not a folder" in capsys.readouterr().err
    assert not_a_dir.read_text() == "keep me"
