"""The lazy batched PRM (planner/motion/prm.py and its helpers): paths re-checked with the
independent checker, count budgets only (no timing)."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
from conftest import PROBLEMS, REPO

from planner.app.registry import run_planner
from planner.core.arm import Arm
from planner.core.budget import Deadline
from planner.core.metrics import Metric, distance
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Problem
from planner.core.result import PlanResult, Status
from planner.core.world import World
from planner.files.problem_file import load_problem
from planner.motion.goals import GoalMode
from planner.motion.lazy_graph import (
    INVALID,
    UNKNOWN,
    VALID_FORWARD,
    AttachedSearch,
    Attachment,
    EdgeTests,
    Layout,
    LazyGraph,
    LazyStats,
    MotionTests,
    lazy_shortest,
)
from planner.motion.neighbours import MetricKeys, NeighbourIndex
from planner.motion.prm import PrmOptions, goal_region, plan_prm
from planner.motion.roadmap import Roadmap, RoadmapOptions
from planner.motion.roadmap_sampling import NodeSampler, reach_states
from planner.motion.space import JointSpace

#: Small batches keep the tests quick; growth rounds (a count) bound every run.
SMALL = {"samples": 300, "gaussian": 150, "bridge": 30, "growth": 1.0, "max_time_s": math.inf, "max_iterations": 30}
CLUTTERED = ("cluttered_motion", "cluttered_pocket_1", "cluttered_pocket_2", "cluttered_pocket_5")


def prm(problem: Problem, seed: int, **kw) -> PlanResult:
    return plan_prm(problem, PrmOptions(**{**SMALL, **kw}), np.random.default_rng(seed))


def assert_solution(problem: Problem, result: PlanResult) -> None:
    assert result.status is Status.SOLVED, result.reason
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.goal_reached
    assert problem.motion.motions_valid(result.path[:-1], result.path[1:]).all()
    assert result.cost == pytest.approx(report.cost)


@pytest.mark.parametrize("name", CLUTTERED)
@pytest.mark.parametrize("seed", range(3))
def test_cluttered_paths_pass_the_checker(name: str, seed: int) -> None:
    problem = load_problem(PROBLEMS / f"{name}.json")
    result = prm(problem, seed)
    assert_solution(problem, result)
    assert np.array_equal(result.path[0], problem.start)
    assert result.extra["roadmap_nodes"] == result.tree_size > 0
    assert result.extra["edges_checked"] >= len(result.path) - 1  # every motion was certified


def test_room_path_and_config_goal(room_motion: Problem) -> None:
    result = prm(room_motion, 0, goal_mode=GoalMode.CONFIG)
    assert_solution(room_motion, result)
    assert np.array_equal(result.path[-1], room_motion.goal.config)  # ends at the goal state exactly


def test_same_seed_same_roadmap_and_path(cluttered_motion: Problem) -> None:
    a, b, c = prm(cluttered_motion, 5), prm(cluttered_motion, 5), prm(cluttered_motion, 6)
    assert np.array_equal(a.path, b.path)
    assert np.array_equal(a.trees[0].configs, b.trees[0].configs)
    assert a.extra["roadmap_edges"] == b.extra["roadmap_edges"]
    assert not np.array_equal(a.trees[0].configs, c.trees[0].configs)


def test_growth_budget_is_a_count() -> None:
    """Elbow up and elbow down are apart (stretched, the arm leaves the world; folded, its links
    overlap): the goal is unreachable and the run stops after exactly its growth rounds."""
    arm = Arm(links=(110.0, 110.0), base=(150.0, 150.0))
    goal_q = np.array([0.3, -1.5])
    problem = Problem(name="elbows", arm=arm, world=World((0.0, 0.0, 300.0, 300.0), ()), start=np.array([0.3, 1.5]),
                      goal=Goal(position=arm.end_effector(goal_q), config=goal_q))
    assert problem.validity.is_valid(np.vstack((problem.start, goal_q))).all()
    result = prm(problem, 0, max_iterations=2, samples=100, gaussian=20, bridge=0, goal_mode=GoalMode.CONFIG)
    assert result.status is Status.TIMEOUT
    assert result.iterations == 2 and result.extra["growth_rounds"] == 2
    assert "growth budget (2 rounds)" in result.reason
    assert "budget_hit" not in result.extra
    assert len(result.path) == 0


def test_cancelled_deadline_stops_at_once(cluttered_motion: Problem) -> None:
    deadline = Deadline()
    deadline.cancel("test")
    result = plan_prm(cluttered_motion, PrmOptions(**SMALL), np.random.default_rng(0), deadline)
    assert result.status is Status.TIMEOUT
    assert result.extra["budget_hit"] == "time"
    assert "stopped: test" in result.reason


def test_registry_row_and_cspace_metric(cluttered_motion: Problem) -> None:
    result = run_planner(cluttered_motion, "prm", {**SMALL, "metric": "cspace"}, seed=1)
    assert_solution(cluttered_motion, result)
    assert result.options["metric"] == "cspace" and result.extra["metric"] == "cspace"
    default = run_planner(cluttered_motion, "prm", SMALL, seed=1)
    assert default.extra["metric"] == cluttered_motion.cost_metric.value


def test_default_options_solve_with_growing_batches(cluttered_motion: Problem) -> None:
    result = plan_prm(cluttered_motion, PrmOptions(max_time_s=math.inf), np.random.default_rng(0))
    assert_solution(cluttered_motion, result)


# ---------------------------------------------------------------------- goal states
@pytest.mark.parametrize("base_angle", [0.0, 0.7])
def test_closed_form_ik_puts_the_end_effector_on_the_target(base_angle: float) -> None:
    arm = Arm(base=(20.0, 10.0), base_angle=base_angle)
    rng = np.random.default_rng(2)
    target = np.array([120.0, 90.0])
    q = reach_states(arm, target, rng.uniform(-math.pi, math.pi, (500, arm.n_joints - 2)))
    assert len(q) > 500  # both elbow branches of most draws
    assert np.abs(arm.end_effector(q) - target).max() < 1e-9
    assert ((q >= -math.pi) & (q < math.pi)).all()
    assert len(reach_states(arm, np.array([900.0, 900.0]), q[:10, 2:])) == 0  # out of reach


def test_reaching_gives_valid_separated_goal_states(cluttered_motion: Problem) -> None:
    sampler = NodeSampler(JointSpace(cluttered_motion.arm), cluttered_motion.validity, np.random.default_rng(0))
    goal = cluttered_motion.goal.position
    q = sampler.reaching(goal, 12, 12 * 1024, 0.1)
    assert len(q) == 12
    assert cluttered_motion.validity.is_valid(q).all()
    assert np.abs(cluttered_motion.arm.end_effector(q) - goal).max() < 1e-9
    d = distance(cluttered_motion.arm, q[:, None, :], q[None, :, :], Metric.CSPACE)
    assert (d[~np.eye(len(q), dtype=bool)] >= 0.1).all()


def test_goal_region_of_a_position_goal(cluttered_motion: Problem) -> None:
    region = goal_region(cluttered_motion, np.random.default_rng(1), PrmOptions(ik_solutions=5))
    assert region.configs.shape == (5, 4)
    goal = cluttered_motion.goal
    reach = np.linalg.norm(cluttered_motion.arm.end_effector(region.configs) - np.asarray(goal.position), axis=1)
    assert (reach <= goal.tolerance).all()
    assert cluttered_motion.validity.is_valid(region.configs).all()


# ---------------------------------------------------------------------- eager edge checks
def test_eager_checks_reject_only_invalid_edges(cluttered_motion: Problem) -> None:
    """An edge the eager states reject is really invalid; without them only folding edges are."""
    eager = Roadmap.build(cluttered_motion, RoadmapOptions(samples=200, gaussian=50, bridge=0, eager_points=1),
                          np.random.default_rng(3))
    lazy = Roadmap.build(cluttered_motion, RoadmapOptions(samples=200, gaussian=50, bridge=0, eager_points=0),
                         np.random.default_rng(3))
    assert np.array_equal(eager.pairs, lazy.pairs)  # same seed, same nodes and edges
    rejected = (eager.status == INVALID) & (lazy.status != INVALID)
    assert rejected.sum() > len(eager.pairs) // 10  # the one state removes many edges up front
    a, b = eager.nodes[eager.pairs[rejected, 0]], eager.nodes[eager.pairs[rejected, 1]]
    assert not cluttered_motion.motion.motions_valid(a, b).any()
    assert (lazy.status[lazy.status != UNKNOWN] == INVALID).all()


def test_refined_certification_gives_the_checkers_verdict(cluttered_motion: Problem) -> None:
    """Small batches start deeper in the bisection; the verdict is the motion checker's own."""
    rm = Roadmap(cluttered_motion, RoadmapOptions(certify_refine=8.0), np.random.default_rng(0))
    rng = np.random.default_rng(4)
    q = rng.uniform(-math.pi, math.pi, (60_000, 4))
    q = q[cluttered_motion.validity.is_valid(q)][:800]
    a, b = q, q + rng.normal(0.0, 0.6, q.shape)
    ok = cluttered_motion.validity.is_valid(b)
    a, b = a[ok], b[ok]
    truth = cluttered_motion.motion.motions_valid(a, b)
    assert 0.2 < truth.mean() < 0.8  # both verdicts are common
    mine = np.concatenate([rm._certify_motions(a[i: i + 2], b[i: i + 2]) for i in range(0, len(a), 2)])
    assert np.array_equal(mine, truth)


# ---------------------------------------------------------------------- maps
@pytest.mark.parametrize("opening", range(4))
def test_gated_pocket_leaves_a_gap_in_its_opening(monkeypatch: pytest.MonkeyPatch, opening: int) -> None:
    monkeypatch.syspath_prepend(str(REPO / "scripts"))
    mc = importlib.import_module("make_cluttered")
    centre, gap = np.array([150.0, 150.0]), 8.0
    world = World((0.0, 0.0, 300.0, 300.0), tuple(mc.pocket(centre, opening, gap)))
    assert len(world.obstacles) == mc.GATED_WALLS and len(mc.pocket(centre, opening)) == mc.OPEN_WALLS
    side = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])[opening]
    across = side[::-1]
    mouth = centre + side * (mc.POCKET_HALF + mc.POCKET_WALL / 2)  # in the middle of the opening's wall
    inside = world.in_obstacle(np.array([centre, mouth + across * (0.45 * gap), mouth - across * (0.45 * gap)]))
    stubs = world.in_obstacle(np.array([mouth + across * (0.55 * gap), mouth - across * (0.55 * gap)]))
    assert not inside.any() and stubs.all()
    with pytest.raises(ValueError):
        mc.pocket(centre, opening, 2 * mc.POCKET_HALF)


@pytest.mark.parametrize("bad", [{"samples": -1}, {"growth": 0.5}, {"neighbours": 0}, {"gaussian_std": 0.0},
                                 {"max_iterations": 0}, {"ik_solutions": 0}, {"samples": 0, "gaussian": 0, "bridge": 0},
                                 {"max_searches": 0}, {"metric": "nope"},
                                 {"eager_points": -1}])
def test_bad_options_raise(bad: dict) -> None:
    with pytest.raises(ValueError):
        PrmOptions(**bad)


# ---------------------------------------------------------------------- neighbours
def _limited_arm() -> Arm:
    return Arm(joint_limits=((-1.0, 2.5), None, None, None))


@pytest.mark.parametrize("metric", list(Metric))
def test_embedding_never_exceeds_the_metric(metric: Metric) -> None:
    arm = _limited_arm()
    rng = np.random.default_rng(0)
    a = rng.uniform(-math.pi, math.pi, (500, 4))
    b = rng.uniform(-math.pi, math.pi, (500, 4))
    a[:, 0], b[:, 0] = rng.uniform(-1.0, 2.5, 500), rng.uniform(-1.0, 2.5, 500)
    keys = MetricKeys(arm, metric)
    ka, kb = keys.keys(a), keys.keys(b)
    embedded = np.linalg.norm(ka - kb, axis=1)
    true = keys.true_distance(a, ka, b, kb)
    assert np.allclose(true, distance(arm, a, b, metric))
    assert (embedded <= true + 1e-9).all()
    if metric is Metric.EE:
        assert np.allclose(embedded, true)


@pytest.mark.parametrize("metric", list(Metric))
def test_nearest_matches_brute_force(metric: Metric) -> None:
    arm = _limited_arm()
    rng = np.random.default_rng(1)
    pts = rng.uniform(-math.pi, math.pi, (400, 4))
    pts[:, 0] = rng.uniform(-1.0, 2.5, 400)
    index = NeighbourIndex(MetricKeys(arm, metric), pts)
    k = 8
    idx, d = index.nearest(pts, k, self_rows=np.arange(len(pts)))
    assert idx.shape == (400, k) and (idx != np.arange(400)[:, None]).all()
    assert (np.diff(d, axis=1) >= 0).all()
    full = distance(arm, pts[:, None, :], pts[None, :, :], metric)
    np.fill_diagonal(full, np.inf)
    assert np.allclose(d, np.take_along_axis(full, idx, 1))  # distances are the true metric
    exact = np.sort(full, axis=1)[:, :k]
    recall = np.mean([len(set(idx[r]) & set(np.argsort(full[r])[:k])) / k for r in range(400)])
    assert recall >= (1.0 if metric is Metric.EE else 0.9), recall
    assert (d[:, -1] <= exact[:, -1] * 1.5).all()


# ---------------------------------------------------------------------- lazy search
def _line_graph() -> tuple[LazyGraph, np.ndarray]:
    """0 - 1 - 3 (short, edge 1-3 invalid) and 0 - 2 - 3 (long)."""
    pairs = np.array([[0, 1], [1, 3], [0, 2], [2, 3]])
    weight = np.array([1.0, 1.0, 2.0, 2.0])
    return LazyGraph(4, pairs, weight, np.zeros(4, dtype=np.int8)), pairs


def test_lazy_search_checks_only_the_candidate_paths() -> None:
    graph, pairs = _line_graph()
    calls: list[np.ndarray] = []

    def certify(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
        calls.append(edges.copy())
        return ~((pairs[edges] == [1, 3]).all(axis=1))

    def screen(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
        return np.ones(len(edges), dtype=bool)

    stats = LazyStats()
    path = lazy_shortest(graph, 0, np.array([3]), EdgeTests(screen=screen, certify=certify), 10, Deadline(), stats)
    assert path.tolist() == [0, 2, 3]
    assert stats.searches == 2 and len(calls) == 2  # one batched certification per candidate
    assert sorted(calls[0].tolist()) == [0, 1]  # the short path's two edges, together
    assert graph.status[1] == INVALID and graph.status[0] == VALID_FORWARD
    assert graph.status[2] != UNKNOWN and graph.status[3] != UNKNOWN


def test_lazy_search_screen_failure_skips_certification() -> None:
    graph, pairs = _line_graph()
    certified: list[int] = []

    def screen(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
        return ~((pairs[edges] == [1, 3]).all(axis=1))

    def certify(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
        certified.extend(edges.tolist())
        return np.ones(len(edges), dtype=bool)

    path = lazy_shortest(graph, 0, np.array([3]), EdgeTests(screen=screen, certify=certify), 10, Deadline(),
                         LazyStats())
    assert path.tolist() == [0, 2, 3]
    assert 1 not in certified and 0 not in certified  # the screened-out path was never certified


def _attached() -> tuple[AttachedSearch, list[set], LazyStats]:
    """The line graph as a roadmap; start S = 4 attached to node 0, goal G = 5 attached to node 3
    and directly to S (invalid). States are the node numbers, so the tests see which edges."""
    graph, _ = _line_graph()
    temp = Attachment(tail=np.array([4, 3, 4]), head=np.array([0, 5, 5]), weight=np.array([1.0, 1.0, 0.5]),
                      status=np.zeros(3, dtype=np.int8))
    calls: list[set] = []
    bad = {(1, 3), (3, 1), (4, 5)}

    def certify(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        calls.append({(int(x), int(y)) for x, y in zip(a[:, 0], b[:, 0])})
        return np.array([(int(x), int(y)) not in bad for x, y in zip(a[:, 0], b[:, 0])])

    def screen(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.ones(len(a), dtype=bool)

    stats = LazyStats()
    states = np.arange(6, dtype=float)[:, None]
    return AttachedSearch(graph, states, temp, 1, np.zeros(0, dtype=np.int64), MotionTests(screen, certify),
                          stats), calls, stats


def test_attached_search_certifies_only_candidate_paths_in_path_order() -> None:
    search, calls, stats = _attached()
    nodes = search.run(10, Deadline())
    assert nodes.tolist() == [4, 0, 2, 3, 5]
    # the direct motion (shortest), then S-0-1-3-G, then S-0-2-3-G: one certification call each
    assert calls[0] == {(4, 5)}
    assert calls[1] == {(4, 0), (0, 1), (1, 3), (3, 5)}
    assert calls[2] == {(0, 2), (2, 3)}  # the edges certified before are not checked again
    assert stats.searches == 3 and len(calls) == 3
    assert search.base.status[1] == INVALID and search.temp.status[2] == INVALID
    assert search.base.status[2] == VALID_FORWARD  # 0 -> 2, the stored direction


def test_attached_search_screens_the_edges_next_to_a_path_coarsely() -> None:
    """With a coarse screen, the path's own unknown edges get the full screen (and count as
    screened), the unknown edges next to it a coarse one (and stay unknown when they pass)."""
    graph, _ = _line_graph()
    temp = Attachment(tail=np.array([4, 3]), head=np.array([0, 5]), weight=np.array([1.0, 1.0]),
                      status=np.zeros(2, dtype=np.int8))
    masks: list[tuple[set, set]] = []

    def screen(a: np.ndarray, b: np.ndarray, coarse: np.ndarray) -> np.ndarray:
        moves = [(int(x), int(y)) for x, y in zip(a[:, 0], b[:, 0])]
        masks.append(({m for m, c in zip(moves, coarse) if not c}, {m for m, c in zip(moves, coarse) if c}))
        return np.ones(len(a), dtype=bool)

    search = AttachedSearch(graph, np.arange(6, dtype=float)[:, None], temp, 1, np.zeros(0, dtype=np.int64),
                            MotionTests(screen, lambda a, b: np.ones(len(a), dtype=bool), coarse=True), LazyStats())
    assert search.run(10, Deadline()).tolist() == [4, 0, 1, 3, 5]
    full, coarse = masks[0]
    assert full == {(4, 0), (0, 1), (1, 3), (3, 5)}  # in the path's direction
    assert {tuple(sorted(m)) for m in coarse} == {(0, 2), (2, 3)}
    assert graph.status[2] == UNKNOWN and graph.status[3] == UNKNOWN  # passed the coarse screen only


def test_attached_search_sees_statuses_changed_elsewhere() -> None:
    """An edge marked invalid in the shared status array is out of the search after a resync."""
    search, calls, _ = _attached()
    search.base.status[1] = INVALID
    search.base.resync()
    search.run(10, Deadline())
    assert all((1, 3) not in c for c in calls)


def test_extended_layout_equals_a_fresh_one() -> None:
    rng = np.random.default_rng(3)
    base = np.unique(np.sort(rng.integers(0, 40, (120, 2)), axis=1), axis=0)
    base = base[base[:, 0] != base[:, 1]]
    extra = np.stack((rng.integers(0, 45, 30), rng.integers(40, 45, 30)), axis=1)
    extra = np.unique(np.sort(extra, axis=1), axis=0)
    extra = extra[extra[:, 0] != extra[:, 1]]
    grown = Layout.of(40, base).extended(45, len(base), extra)
    fresh = Layout.of(45, np.vstack((base, extra)))
    assert np.array_equal(grown.indptr, fresh.indptr)
    assert np.array_equal(grown.indices, fresh.indices)
    assert np.array_equal(grown.entry_edge, fresh.entry_edge)


def test_planning_on_a_saved_roadmap(tmp_path, cluttered_motion: Problem) -> None:
    from planner.motion.prm import runner_with
    from planner.motion.roadmap import Roadmap, RoadmapOptions, load_roadmap

    built = Roadmap.build(cluttered_motion, RoadmapOptions(samples=300, gaussian=150, bridge=30),
                          np.random.default_rng(0))
    built.save(tmp_path / "rm.npz")
    opts = PrmOptions(**SMALL)
    runs = [runner_with(load_roadmap(tmp_path / "rm.npz", cluttered_motion))(
        cluttered_motion, opts, np.random.default_rng(4)) for _ in range(2)]
    assert_solution(cluttered_motion, runs[0])
    assert np.array_equal(runs[0].path, runs[1].path)  # the file and the seed decide the path
    assert runs[0].extra["roadmap_nodes"] >= len(built)
