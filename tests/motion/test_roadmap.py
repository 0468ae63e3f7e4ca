"""The reusable roadmap (planner/motion/roadmap.py): queries, the leg interface, persistence."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from planner.core.metrics import Metric, distance, path_cost
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.world import World
from planner.files.errors import InputError
from planner.motion.goals import make_goal_region
from planner.motion.lazy_graph import CERTIFIED, INVALID, VALID
from planner.motion.roadmap import Roadmap, RoadmapOptions, load_roadmap

OPTIONS = RoadmapOptions(samples=300, gaussian=150, bridge=30)


@pytest.fixture(scope="module")
def roadmap(cluttered_motion: Problem) -> Roadmap:
    rm = Roadmap.build(cluttered_motion, OPTIONS, np.random.default_rng(0))
    rm.grow()
    return rm


def valid_configs(problem: Problem, count: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (200_000, problem.arm.n_joints))
    return q[problem.validity.is_valid(q)][:count]


def assert_certified(problem: Problem, path: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    assert np.array_equal(path[0], a) and np.array_equal(path[-1], b)
    report = check_path(problem.with_endpoints(a, None), path)
    assert report.valid, report.problems
    assert problem.motion.motions_valid(path[:-1], path[1:]).all()


def test_many_queries_on_one_roadmap(cluttered_motion: Problem, roadmap: Roadmap) -> None:
    q = valid_configs(cluttered_motion, 12, 3)
    found = 0
    for a, b in zip(q[:6], q[6:]):
        path = roadmap.connect(a, b)
        if path is not None:
            assert_certified(cluttered_motion, path, a, b)
            found += 1
    assert found >= 4  # random valid pairs of a cluttered map: most are connected


def test_query_reaches_a_goal_state(cluttered_motion: Problem, roadmap: Roadmap) -> None:
    goal = make_goal_region(cluttered_motion, np.random.default_rng(0))
    out = roadmap.query(cluttered_motion.start, goal.configs, goal_test=goal.reached)
    assert out.path is not None
    report = check_path(cluttered_motion, out.path)
    assert report.valid and report.goal_reached


def test_connect_without_roadmap_nodes_is_the_direct_motion_or_none(room_motion: Problem) -> None:
    empty = Roadmap(room_motion, OPTIONS, np.random.default_rng(0))
    a, b = room_motion.start, room_motion.goal.config
    assert not room_motion.motion.motion_valid(a, b)  # the wall is in the way
    assert empty.connect(a, b) is None
    near = room_motion.start + np.array([0.05, 0.0, 0.0, 0.0])
    assert np.array_equal(empty.connect(a, near), np.vstack((a, near)))
    grown = Roadmap.build(room_motion, OPTIONS, np.random.default_rng(0))
    assert_certified(room_motion, grown.connect(a, b), a, b)


def test_costs_are_true_path_costs(cluttered_motion: Problem, roadmap: Roadmap) -> None:
    q = valid_configs(cluttered_motion, 5, 7)
    cost = roadmap.costs(q)
    assert cost.shape == (5, 5)
    assert np.array_equal(cost, cost.T) and (np.diag(cost) == 0).all()
    metric = roadmap.metric
    for i in range(5):
        for j in range(i + 1, 5):
            if not np.isfinite(cost[i, j]):
                continue
            # never shorter than the straight distance, never longer than the path connect finds
            assert cost[i, j] >= float(distance(cluttered_motion.arm, q[i], q[j], metric)) - 1e-9
            path = roadmap.connect(q[i], q[j])
            assert path is not None
            assert cost[i, j] <= path_cost(cluttered_motion.arm, path, metric) + 1e-6
    assert np.isfinite(cost).sum() >= 5 + 2 * 6  # most pairs are connected


def test_certify_marks_every_edge(cluttered_motion: Problem) -> None:
    rm = Roadmap.build(cluttered_motion, RoadmapOptions(samples=80, gaussian=20, bridge=0), np.random.default_rng(2))
    rm.certify()
    assert np.isin(rm.status, (VALID, INVALID)).all()
    ok = rm.status == VALID
    a, b = rm.nodes[rm.pairs[:, 0]], rm.nodes[rm.pairs[:, 1]]
    assert cluttered_motion.motion.motions_valid(a[ok], b[ok]).all()
    assert cluttered_motion.motion.motions_valid(b[ok], a[ok]).all()
    assert not cluttered_motion.motion.motions_valid(a[~ok], b[~ok]).any()


def test_growth_keeps_what_was_learned(cluttered_motion: Problem) -> None:
    rm = Roadmap.build(cluttered_motion, OPTIONS, np.random.default_rng(4))
    goal = make_goal_region(cluttered_motion, np.random.default_rng(0))
    rm.query(cluttered_motion.start, goal.configs)
    before = {tuple(p): s for p, s in zip(rm.pairs.tolist(), rm.status.tolist()) if s != 0}
    assert before
    rm.grow()
    after = {tuple(p): s for p, s in zip(rm.pairs.tolist(), rm.status.tolist())}
    assert all(after[p] == s for p, s in before.items())


def test_same_seed_same_roadmap(cluttered_motion: Problem) -> None:
    a = Roadmap.build(cluttered_motion, OPTIONS, np.random.default_rng(9))
    b = Roadmap.build(cluttered_motion, OPTIONS, np.random.default_rng(9))
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.pairs, b.pairs)
    assert np.array_equal(a.weight, b.weight)


# ---------------------------------------------------------------------- persistence
def test_save_load_round_trip(tmp_path, cluttered_motion: Problem, roadmap: Roadmap) -> None:
    out = tmp_path / "rm.npz"
    roadmap.save(out)
    back = load_roadmap(out, cluttered_motion)
    for name in ("nodes", "pairs", "weight", "status"):
        assert np.array_equal(getattr(back, name), getattr(roadmap, name))
    assert back.options == roadmap.options and back.batches == roadmap.batches
    assert np.isin(back.status, CERTIFIED).any()  # the queries' certificates were kept
    # the generator state travels too: growing both gives the same nodes
    copy = load_roadmap(out, cluttered_motion)
    back.grow()
    copy.grow()
    assert np.array_equal(back.nodes, copy.nodes)
    assert not list(tmp_path.glob(".rm*"))  # no temporary file left behind


def test_stale_roadmap_is_refused(tmp_path, cluttered_motion: Problem, room_motion: Problem,
                                  roadmap: Roadmap) -> None:
    out = tmp_path / "rm.npz"
    roadmap.save(out)
    with pytest.raises(InputError, match="built for another world") as err:
        load_roadmap(out, room_motion)
    assert err.value.field == "signature.world" and str(out) in str(err.value)
    moved = dataclasses.replace(cluttered_motion, arm=dataclasses.replace(cluttered_motion.arm, base=(1.0, 0.0)))
    with pytest.raises(InputError, match="another arm"):
        load_roadmap(out, moved)
    with pytest.raises(InputError, match="another metric"):
        load_roadmap(out, cluttered_motion.with_cost(Metric.CSPACE))
    assert load_roadmap(out, cluttered_motion.with_cost(Metric.CSPACE), metric=Metric.JOINTS) is not None
    shifted = World(cluttered_motion.world.bounds,
                    (cluttered_motion.world.obstacles[0] + 1.0, *cluttered_motion.world.obstacles[1:]))
    with pytest.raises(InputError, match="another world"):
        load_roadmap(out, dataclasses.replace(cluttered_motion, world=shifted))


def test_bad_files_are_refused(tmp_path, cluttered_motion: Problem, roadmap: Roadmap) -> None:
    text = tmp_path / "x.npz"
    text.write_text("not a zip")
    with pytest.raises(InputError, match="not a roadmap file"):
        load_roadmap(text, cluttered_motion)
    with pytest.raises(InputError, match="cannot read"):
        load_roadmap(tmp_path / "missing.npz", cluttered_motion)
    good = tmp_path / "good.npz"
    roadmap.save(good)
    with np.load(good) as data:
        arrays = {k: data[k] for k in data.files}
    cases = {
        "pairs": {**arrays, "pairs": arrays["pairs"] + len(arrays["nodes"])},
        "status": {**arrays, "status": np.full_like(arrays["status"], 7)},
        "weight": {**arrays, "weight": -arrays["weight"]},
        "meta.version": {**arrays, "meta": np.array(json.dumps({**json.loads(str(arrays["meta"])), "version": 99}))},
    }
    for field, content in cases.items():
        bad = tmp_path / f"bad_{field}.npz"
        np.savez(bad, **content)
        with pytest.raises(InputError) as err:
            load_roadmap(bad, cluttered_motion)
        assert err.value.field == field
    missing = tmp_path / "missing_nodes.npz"
    np.savez(missing, **{k: v for k, v in arrays.items() if k != "nodes"})
    with pytest.raises(InputError, match="missing"):
        load_roadmap(missing, cluttered_motion)
