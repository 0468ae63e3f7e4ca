"""Pictures: the data behind them (frames, when points are seen) and the files written.

Figures are drawn on the Agg canvas; tests check the artists' data and the files' contents
(format, size, frame count), never pixels.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from planner.app import viz
from planner.core.arm import Arm
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status, Tree
from planner.core.world import World
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

#: A path through the room of ``room_inspection``: its waypoints see one point, but the camera
#: sweeps over many more while moving between them (the path ignores the walls; visibility
#: does not care).
SWEEP_PATH = np.array([[0.78, -0.78, 0.0, 0.0], [1.2, -0.5, 0.3, 0.2], [1.0, 0.2, 0.6, 0.8],
                       [0.3, 0.15, 1.0, 1.1], [0.2, 0.4, 1.0, 1.5]])


@pytest.fixture()
def ax():
    fig = viz.new_figure((4.0, 4.0))
    return fig.add_subplot()


def _result(problem: Problem, path: np.ndarray, trees: tuple[Tree, ...] = ()) -> PlanResult:
    cost = check_path(problem, path).cost if len(path) else math.inf
    return PlanResult(path=path, status=Status.SOLVED if len(path) else Status.FAILED, cost=cost,
                      iterations=10, time_s=0.01, tree_size=sum(len(t) for t in trees),
                      reason="test", planner="test", trees=trees)


# ---------------------------------------------------------------------- frames
def test_frames_are_evenly_spaced_in_workspace_motion(room_motion: Problem) -> None:
    path = np.array([room_motion.start, [1.0, 0.2, 0.6, 0.8], room_motion.goal.config])
    spacing = 3.0
    fr = viz.motion_frames(room_motion, path, spacing)
    motion = room_motion.motion
    np.testing.assert_allclose(fr.configs[0], path[0])
    np.testing.assert_allclose(fr.configs[-1], path[-1], atol=1e-12)
    total = motion.displacement_bound(path[:-1], path[1:]).sum()
    np.testing.assert_allclose(fr.waypoint_s, np.concatenate(([0.0], np.cumsum(
        motion.displacement_bound(path[:-1], path[1:])))))
    assert len(fr) == math.ceil(total / spacing) + 1
    np.testing.assert_allclose(np.diff(fr.s), total / (len(fr) - 1))
    steps = motion.displacement_bound(fr.configs[:-1], fr.configs[1:])
    assert steps.max() <= spacing + 1e-9
    # frames lie in order on the motion: their steps add up to no more than the whole motion,
    # and within one straight segment exactly to its length
    assert steps.sum() <= total + 1e-9
    inside_first = fr.s <= fr.waypoint_s[1]
    np.testing.assert_allclose(steps[inside_first[1:]].sum(), fr.s[inside_first][-1], rtol=1e-9)


def test_frames_are_capped_and_degenerate_paths_work(room_motion: Problem) -> None:
    path = np.array([room_motion.start, room_motion.goal.config])
    assert len(viz.motion_frames(room_motion, path, 0.01, max_samples=7)) == 7
    one = viz.motion_frames(room_motion, path[:1], 1.0)
    assert len(one) == 1 and one.s.tolist() == [0.0]
    still = viz.motion_frames(room_motion, np.repeat(path[:1], 3, axis=0), 1.0)
    assert len(still) == 1 and still.waypoint_s.tolist() == [0.0, 0.0, 0.0]
    # a zero-length segment in the middle is skipped, not divided by
    mid = viz.motion_frames(room_motion, np.array([path[0], path[0], path[1]]), 5.0)
    assert np.isfinite(mid.configs).all()
    np.testing.assert_allclose(mid.configs[-1], path[1], atol=1e-12)
    with pytest.raises(ValueError):
        viz.motion_frames(room_motion, path, 0.0)


def test_frames_follow_the_shortest_arc(room_motion: Problem) -> None:
    # joint 0 from +3 to -3 rad: the short way passes through pi, not through 0
    a = np.array([3.0, 0.0, 0.0, 0.0])
    b = np.array([-3.0, 0.0, 0.0, 0.0])
    fr = viz.motion_frames(room_motion, np.array([a, b]), 5.0)
    assert np.all(np.abs(fr.configs[:, 0]) >= 3.0 - 1e-9)


# ---------------------------------------------------------------------- points seen
def test_points_change_colour_when_first_seen(room_inspection: Problem) -> None:
    fr = viz.motion_frames(room_inspection, SWEEP_PATH, 4.0)
    first = viz.first_seen(room_inspection, SWEEP_PATH, fr)
    states = first.states(fr.s)
    assert states.shape == (len(fr), room_inspection.n_points)
    # nothing is seen from the start; states only ever move up, one frame at a time
    start_sees = room_inspection.visibility.seen(SWEEP_PATH[0])
    assert not start_sees.any() and (states[0] == viz.PointState.UNSEEN).all()
    assert (np.diff(states.astype(int), axis=0) >= 0).all()
    # at the end, "seen at a waypoint" is exactly what the independent checker counts
    report = check_path(room_inspection, SWEEP_PATH)
    at_waypoint = np.nonzero(states[-1] == viz.PointState.AT_WAYPOINT)[0]
    assert at_waypoint.tolist() == report.seen
    # the camera sweeps over more points than the waypoints see
    in_motion = np.nonzero(states[-1] == viz.PointState.IN_MOTION)[0]
    assert len(in_motion) >= 5
    # a point turns at the first frame whose camera sees it
    seen = room_inspection.visibility.seen(fr.configs)
    for p in in_motion:
        k = int(np.argmax(seen[:, p]))
        assert states[k, p] == viz.PointState.IN_MOTION
        assert (states[:k, p] == viz.PointState.UNSEEN).all()
    # a point seen at waypoint i is counted from the first frame at or after that waypoint
    wp_seen = room_inspection.visibility.seen(SWEEP_PATH)
    for p in at_waypoint:
        i = int(np.argmax(wp_seen[:, p]))
        k = int(np.searchsorted(fr.s, fr.waypoint_s[i]))
        assert states[k, p] == viz.PointState.AT_WAYPOINT
        assert (states[:k, p] != viz.PointState.AT_WAYPOINT).all()


def test_first_seen_without_points(room_motion: Problem) -> None:
    fr = viz.motion_frames(room_motion, SWEEP_PATH, 5.0)
    first = viz.first_seen(room_motion, SWEEP_PATH, fr)
    assert first.waypoint.shape == (0,) and first.states(fr.s).shape == (len(fr), 0)


# ---------------------------------------------------------------------- drawing on an Axes
def test_draw_world_and_arm(ax, room_inspection: Problem) -> None:
    drawn = viz.draw_world(ax, room_inspection)
    assert len(drawn["obstacles"]) == len(room_inspection.world.obstacles)
    np.testing.assert_allclose(drawn["points"].get_offsets(), room_inspection.inspection.points)
    assert ax.get_aspect() == 1.0 and ax.get_xlabel() and ax.get_ylabel()
    xmin, ymin, xmax, ymax = room_inspection.world.bounds
    assert ax.get_xlim()[0] < xmin and ax.get_xlim()[1] > xmax
    assert ax.get_ylim()[0] < ymin and ax.get_ylim()[1] > ymax
    q = np.array([0.3, 0.15, 1.0, 1.1])
    arm = viz.draw_arm(ax, room_inspection.arm, q, camera=True,
                       world_bounds=room_inspection.world.bounds)
    pts = room_inspection.arm.joint_positions(q)
    np.testing.assert_allclose(np.column_stack(arm.links.get_data()), pts)
    heading = math.degrees(float(room_inspection.arm.heading(q)))
    half = math.degrees(room_inspection.arm.fov / 2)
    assert arm.cone.r == room_inspection.arm.range
    np.testing.assert_allclose(arm.cone.center, pts[-1])
    np.testing.assert_allclose([arm.cone.theta1, arm.cone.theta2], [heading - half, heading + half])
    # recolouring: seen points get the "seen" face colour
    states = np.zeros(room_inspection.n_points, np.int8)
    states[[0, 5]] = viz.PointState.AT_WAYPOINT
    viz.set_point_states(drawn["points"], states)
    faces = drawn["points"].get_facecolors()
    assert np.allclose(faces[0], faces[5]) and not np.allclose(faces[0], faces[1])


def test_unlimited_range_cone_is_long_and_clipped_to_the_world(ax) -> None:
    arm = Arm(range=None)
    world = World(bounds=(0.0, 0.0, 300.0, 200.0))
    drawing = viz.draw_arm(ax, arm, np.zeros(4), camera=True, world_bounds=world.bounds)
    assert drawing.cone.r >= math.hypot(300.0, 200.0)
    # matplotlib turns an axis-aligned rectangle clip path into a clip box (display units)
    corners = ax.transData.inverted().transform(drawing.cone.get_clip_box().get_points())
    np.testing.assert_allclose(corners.ravel(), world.bounds, atol=1e-6)


def test_draw_tree_and_path(ax, room_motion: Problem) -> None:
    rng = np.random.default_rng(1)
    configs = rng.uniform(-np.pi, np.pi, (30, 4))
    parents = np.concatenate(([-1], rng.integers(0, np.arange(1, 30))))
    artists = viz.draw_tree(ax, room_motion.arm, Tree(configs, parents), edges=True)
    lines, dots = artists
    assert len(lines.get_segments()) == 29 and len(dots.get_offsets()) == 30
    np.testing.assert_allclose(dots.get_offsets(), room_motion.arm.end_effector(configs))
    path = np.array([room_motion.start, room_motion.goal.config])
    drawn = viz.draw_path(ax, room_motion, path, ghosts=3)
    trace = np.column_stack(drawn["trace"].get_data())
    np.testing.assert_allclose(trace[0], room_motion.arm.end_effector(path[0]))
    np.testing.assert_allclose(trace[-1], room_motion.arm.end_effector(path[-1]), atol=1e-9)
    assert len(drawn["ghosts"]) == 3
    assert viz.draw_tree(ax, room_motion.arm, Tree(np.zeros((0, 4)), np.zeros(0, int))) == []


def test_experiment_plots_draw_one_series_per_setting(ax) -> None:
    t = np.array([0.1, 0.2, 0.5])
    viz.draw_success_vs_time(ax, {"a": (t, np.array([0.2, 0.5, 1.0])), "b": (t, np.zeros(3))})
    assert len(ax.get_lines()) == 2
    assert [x.get_text() for x in ax.get_legend().get_texts()] == ["a", "b"]


# ---------------------------------------------------------------------- files
@pytest.mark.slow
def test_save_plan_png(tmp_path: Path, room_motion: Problem, room_inspection: Problem) -> None:
    rng = np.random.default_rng(0)
    configs = rng.uniform(-np.pi, np.pi, (50, 4))
    tree = Tree(configs, np.concatenate(([-1], np.zeros(49, int))))
    out = tmp_path / "plan.png"
    out.write_bytes(b"old")
    viz.save_plan_png(room_motion, _result(room_motion, np.array([room_motion.start,
                                                                   room_motion.goal.config]),
                                           (tree, tree)), out)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 500
    viz.save_plan_png(room_inspection, _result(room_inspection, SWEEP_PATH), tmp_path / "i.png")
    viz.save_plan_png(room_motion, _result(room_motion, np.zeros((0, 4))), tmp_path / "none.png")
    viz.save_problem_png(room_inspection, tmp_path / "problem.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["i.png", "none.png", "plan.png",
                                                           "problem.png"]


def test_save_animation_gif(tmp_path: Path, room_inspection: Problem) -> None:
    out = tmp_path / "motion.gif"
    n = viz.save_animation(room_inspection, SWEEP_PATH, out, fps=10, max_frames=12, dpi=40)
    assert n == 12
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 12 and im.size == (200, 200)
        assert im.info["duration"] == 100
    assert [p.name for p in tmp_path.iterdir()] == ["motion.gif"]
    course = load_problem(Path(__file__).resolve().parents[2] / "problems" / "room_motion.json")
    short = viz.save_animation(course, SWEEP_PATH[:2], tmp_path / "m.gif", spacing=50.0, dpi=30)
    bound = course.motion.displacement_bound(SWEEP_PATH[0], SWEEP_PATH[1])
    assert short == math.ceil(bound / 50.0) + 1


def test_save_animation_rejects_unknown_formats(tmp_path: Path, room_motion: Problem) -> None:
    with pytest.raises(InputError, match="unsupported animation format"):
        viz.save_animation(room_motion, SWEEP_PATH, tmp_path / "x.avi")
    from matplotlib import animation

    if not animation.writers.is_available("ffmpeg"):
        with pytest.raises(InputError, match="ffmpeg"):
            viz.save_animation(room_motion, SWEEP_PATH, tmp_path / "x.mp4")
    assert list(tmp_path.iterdir()) == []


def test_importing_viz_does_not_import_matplotlib() -> None:
    code = "import sys, planner.app.viz; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.slow
def test_default_spacing_scales_with_the_world(tmp_path: Path, room_motion: Problem) -> None:
    from planner.files.problem_file import problem_from_dict, problem_to_dict

    data = problem_to_dict(room_motion)
    scale = 0.01
    data["world"]["bounds"] = [v * scale for v in data["world"]["bounds"]]
    data["world"]["obstacles"] = [[[x * scale, y * scale] for x, y in ring]
                                  for ring in data["world"]["obstacles"]]
    data["robot"]["links"] = [v * scale for v in data["robot"]["links"]]
    data["robot"]["range"] *= scale
    data["goal"]["tolerance"] *= scale
    small = problem_from_dict(data)
    path = SWEEP_PATH[:3]
    big_n = viz.save_animation(room_motion, path, tmp_path / "big.gif", max_frames=500, dpi=12)
    small_n = viz.save_animation(small, path, tmp_path / "small.gif", max_frames=500, dpi=12)
    assert small_n == big_n > 20


def test_example_trees_and_progress_plots(tmp_path, room_motion) -> None:
    from PIL import Image

    from planner.app import viz
    from planner.core.result import Tree

    path = np.array([room_motion.start, room_motion.start + 0.1])
    tree = Tree(np.array([room_motion.start, room_motion.start + 0.1]), np.array([-1, 0]))
    panels = [({"seed": s, "success": s != 1, "status": "timeout", "cost": 12.5}, path, (tree,))
              for s in range(3)]
    out = tmp_path / "trees.png"
    viz.save_example_trees(room_motion, panels, out, title="t")
    with Image.open(out) as im:
        width, height = im.size
    assert width > 2.5 * height  # three panels side by side
    t = np.linspace(0.0, 1.0, 5)
    band = (np.array([0, 0.2, 0.5, 1, 1.0]), np.zeros(5), np.ones(5))
    written = viz.save_progress_plots(tmp_path / "p_", {"a": (t, band, band)}, title="p")
    assert [p.name for p in written] == ["p_coverage_over_time.png", "p_cost_over_time.png"]
    assert all(p.is_file() for p in written)
