"""``planner bench`` on Dask: a real LocalCluster of 2 worker processes.

The same grid gives the same records on the cluster as in the local pool (timing and place
fields aside); a worker killed mid-grid loses no run (its run is retried); a run that kills its
worker every time is recorded as ``error``; an interrupted grid resumes with only the missing runs.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.app import experiments as ex
from planner.app import records as rec
from planner.app.runners import LOCAL_DASK_CONFIG, DaskRunner, PoolRunner, Stop, local_start_method
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow

#: Seeds whose run kills its worker process every time.
KILLER_SEED = 1


def slow_planner(problem: Problem, kind: str, options: dict[str, Any], seed: int) -> PlanResult:
    """A straight path to the goal after ``options["sleep_s"]`` seconds (a stand-in for planning)."""
    time.sleep(options.get("sleep_s", 0.0))
    path = np.array([problem.start, problem.goal.config])
    return PlanResult(path=path, status=Status.SOLVED, cost=0.0, iterations=seed, time_s=0.01,
                      tree_size=2, reason="fake", planner=kind, options=dict(options))


def killer_planner(problem: Problem, kind: str, options: dict[str, Any], seed: int) -> PlanResult:
    """:func:`slow_planner`, except that seed :data:`KILLER_SEED` kills its worker process."""
    if seed == KILLER_SEED:
        os._exit(1)
    return slow_planner(problem, kind, options, seed)


def overlapping_killer(problem: Problem, kind: str, options: dict[str, Any], seed: int) -> PlanResult:
    """:func:`killer_planner`, but seeds 0 and :data:`KILLER_SEED` first meet: each marks a file
    in ``options["flags"]`` and waits (up to 30 s) for the other's, so both are running at once."""
    flags = Path(options["flags"])
    if seed in (0, KILLER_SEED):
        (flags / str(seed)).touch()
        other = flags / str(KILLER_SEED - seed)
        deadline = time.monotonic() + 30.0
        while not other.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
    return killer_planner(problem, kind, options, seed)


@pytest.fixture(scope="module")
def cluster() -> DaskRunner:
    with DaskRunner("local:2") as runner:
        yield runner


@pytest.fixture()
def open_motion(tmp_path: Path) -> str:
    from planner.files.atomic import write_json_atomic

    path = tmp_path / "open.json"
    write_json_atomic(path, {"name": "open", "world": {"bounds": [-250, -250, 250, 250], "obstacles": []},
                             "start": [0, 0, 0, 0], "goal": {"config": [1.0, 0.5, 0.3, 0.2]}})
    return str(path)


def test_same_records_as_the_local_pool(cluster: DaskRunner, problems_dir: Path) -> None:
    files = [str(problems_dir / "room_motion.json"), str(problems_dir / "cluttered_motion.json")]
    settings = [ex.Setting("rrt-connect"), ex.Setting("rrt", (("goal_bias", 0.2),))]
    specs = ex.make_specs(files, settings, range(3), {"max_iterations": 300, "max_time_s": 60.0})
    with PoolRunner(2) as pool:
        local = ex.run_experiments(specs, runner=pool)
    dask = ex.run_experiments(specs, runner=cluster)
    assert len(dask) == 12
    assert [rec.comparable(r) for r in dask] == [rec.comparable(r) for r in local]
    workers = set(cluster.worker_addresses())
    assert len(workers) == 2 and {r["worker"] for r in dask} <= workers
    assert all(r["worker"].startswith("local:") for r in local)
    assert {r["host"] for r in dask} == {r["host"] for r in local}


def test_a_worker_killed_mid_grid_loses_no_run(cluster: DaskRunner, open_motion: str) -> None:
    specs = ex.make_specs([open_motion], [ex.Setting("fake")], range(10), {"sleep_s": 0.3})
    pids = cluster.client.run(os.getpid)
    killed: list[int] = []

    def progress(state: ex.GridProgress) -> None:
        if state.done == 2 and not killed:
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)  # mid-run: every worker holds one run at a time
            killed.append(victim)

    records = ex.run_experiments(specs, runner=cluster, planner_fn=slow_planner, progress=progress)
    assert killed and [r["seed"] for r in records] == list(range(10))
    assert all(r["success"] and r["status"] == "solved" for r in records)  # retried, not lost
    cluster.client.wait_for_workers(2, timeout=60)


def test_a_run_that_kills_its_worker_twice_is_an_error(cluster: DaskRunner, open_motion: str,
                                                       tmp_path: Path) -> None:
    specs = ex.make_specs([open_motion], [ex.Setting("fake")], range(4))
    records = ex.run_experiments(specs, runner=cluster, planner_fn=killer_planner, out_dir=tmp_path)
    assert [r["seed"] for r in records] == [0, 1, 2, 3]
    bad = records[KILLER_SEED]
    assert bad["status"] == "error" and "died 2 times" in bad["reason"] and not bad["success"]
    assert all(r["success"] for r in records if r["seed"] != KILLER_SEED)
    assert len(ex.read_records(tmp_path / "runs.jsonl")) == 4
    cluster.client.wait_for_workers(2, timeout=60)


def test_resume_after_an_interrupted_grid_runs_only_the_missing(cluster: DaskRunner, open_motion: str,
                                                                tmp_path: Path) -> None:
    specs = ex.make_specs([open_motion], [ex.Setting("fake", (("goal_bias", 0.1),)), ex.Setting("fake")],
                          range(4), {"sleep_s": 0.1})
    stop = Stop()

    def progress(state: ex.GridProgress) -> None:
        if state.done >= 3:
            stop.request()

    first = ex.run_experiments(specs, runner=cluster, planner_fn=slow_planner, out_dir=tmp_path,
                               stop=stop, progress=progress)
    assert 3 <= len(first) < 8
    states: list[ex.GridProgress] = []
    second = ex.run_experiments(specs, runner=cluster, planner_fn=slow_planner, out_dir=tmp_path,
                                progress=states.append)
    assert states[0].skipped == len(first) and states[-1].done == 8 - len(first)
    assert [r["seed"] for r in second] == [0, 1, 2, 3] * 2
    logged = ex.read_records(tmp_path / "runs.jsonl")
    assert len(logged) == 8 and len({rec.run_key(r) for r in logged}) == 8


def _worker_setup() -> tuple[str | None, dict[str, Any], int]:
    """In a worker: its BLAS thread setting, its Dask configuration of :data:`LOCAL_DASK_CONFIG`, its parent."""
    import dask

    return (os.environ.get("OMP_NUM_THREADS"), {k: dask.config.get(k) for k in LOCAL_DASK_CONFIG},
            os.getppid())


def test_local_workers_are_single_threaded_quiet_and_forked_from_a_server() -> None:
    with DaskRunner("local:2") as fresh:  # the shared cluster's workers may be restarted ones
        setups = list(fresh.client.run(_worker_setup).values())
        scheduler = fresh.client.run_on_scheduler(lambda dask_scheduler: (
            dask_scheduler.WORKER_SATURATION, dask_scheduler.allowed_failures,
            "stealing" in dask_scheduler.extensions))
    assert len(setups) == 2
    assert all(omp == "1" and config == LOCAL_DASK_CONFIG for omp, config, _ in setups)
    assert all(not config["distributed.worker.profile.enabled"] for _, config, _ in setups)
    assert scheduler == (1.0, 1, False)
    if local_start_method() == "forkserver":  # not spawned one by one from this process
        assert all(parent != os.getpid() for _, _, parent in setups)
        assert len({parent for _, _, parent in setups}) == 1


def test_the_local_pool_also_retries_then_records_an_error(open_motion: str, tmp_path: Path) -> None:
    # Seed 0 and the killer meet first and seed 0 then sleeps, so it is usually in flight when the
    # pool breaks: it must be re-run, not failed with the killer (tests/app/test_pool_runner.py
    # checks the accounting on a simulated pool, break by break).
    specs = ex.make_specs([open_motion], [ex.Setting("fake")], range(4), {"flags": str(tmp_path), "sleep_s": 0.5})
    with PoolRunner(2) as pool:
        records = ex.run_experiments(specs, runner=pool, planner_fn=overlapping_killer)
    assert [r["status"] for r in records] == ["solved", "error", "solved", "solved"]
    assert "died 2 times" in records[KILLER_SEED]["reason"]


def test_cli_bench_on_a_local_cluster_then_resumed(tmp_path: Path, problems_dir: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from planner.app.cli import main

    out = tmp_path / "bench"
    argv = ["bench", str(problems_dir / "room_motion.json"), "--planner", "rrt-connect", "--seeds", "3",
            "--max-iterations", "300", "--scheduler", "local:2", "--out", str(out)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "3 runs on 2 Dask worker(s) at local:2" in err and "3/3" in err
    records = ex.read_records(out / "runs.jsonl")
    assert len(records) == 3 and all(r["worker"].startswith("tcp://") for r in records)
    assert (out / "room_motion_rrt-connect_trees.png").is_file()
    assert len(list((out / "examples").glob("*.npz"))) == 3
    assert main([*argv[:5], "4", *argv[6:]]) == 0  # one more seed: only it runs
    err = capsys.readouterr().err
    assert "3 already recorded" in err and "1/1" in err
    assert len(ex.read_records(out / "runs.jsonl")) == 4


def test_cli_bench_refuses_a_bad_scheduler(tmp_path: Path, problems_dir: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from planner.app.cli import main

    code = main(["bench", str(problems_dir / "room_motion.json"), "--scheduler", "local:0",
                 "--out", str(tmp_path / "o")])
    assert code == 2 and "--scheduler: expected local:N" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
