"""Pictures of problems, plans and experiments (matplotlib, imported lazily).

Two layers:

* ``draw_*`` functions draw onto a matplotlib ``Axes`` you pass in and return what they drew;
  they never create figures or write files, so they compose into your own figures;
* ``save_*`` functions build a figure with the Agg canvas (no pyplot, no GUI) and write it
  atomically: rendered to a temporary file in the target folder, then renamed over it.

Motion is drawn as it happens: between waypoints every joint turns along its shortest arc
(:func:`planner.core.metrics.interpolate`), so the end effector traces curves, not the straight
segments between waypoint positions. :func:`motion_frames` samples that motion evenly in
workspace motion (by :meth:`planner.core.motion_check.MotionChecker.displacement_bound`, the most any arm
point moves), which is what the end-effector trace and the animation frames use.

matplotlib is imported inside the functions that need it, so ``import planner.app.viz`` costs
nothing and the data functions (:func:`motion_frames`, :func:`first_seen`) run without it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.arm import Arm
from planner.core.metrics import interpolate
from planner.core.problem import Problem
from planner.core.result import PlanResult, Tree
from planner.files.atomic import atomic_output
from planner.files.errors import InputError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

# ---------------------------------------------------------------------- style
#: Okabe-Ito colours (readable with colour-vision deficiencies and in greyscale print).
ARM_COLOR = "#0072B2"
TRACE_COLOR = "#E69F00"
CONE_COLOR, CONE_EDGE = "#F0E442", "#B8A700"
SEEN_COLOR = "#009E73"
UNSEEN_COLOR = "#D55E00"
GOAL_COLOR = "#CC79A7"
START_COLOR = "#000000"
TREE_COLORS = ("#7F7F7F", "#56B4E9")
OBSTACLE_FACE, OBSTACLE_EDGE = "#BDBDBD", "#424242"
BASE_COLOR = "#424242"
#: Every colour of the style (kept exactly in GIF palettes).
STYLE_COLORS = (ARM_COLOR, TRACE_COLOR, CONE_COLOR, CONE_EDGE, SEEN_COLOR, UNSEEN_COLOR, GOAL_COLOR,
                START_COLOR, *TREE_COLORS, OBSTACLE_FACE, OBSTACLE_EDGE, "#FFFFFF")
#: Colours of the series in experiment plots, one per setting (cycled).
SERIES_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
                 "#F0E442")

#: Margin around the world bounds in pictures (fraction of the larger side).
VIEW_MARGIN = 0.03
#: Alpha of the ghost arms drawn along a path.
GHOST_ALPHA = 0.3
#: Tree markers: total marker area shared by the vertices, clipped to this range (points^2).
TREE_MARKER_BUDGET = 2000.0
TREE_MARKER_RANGE = (1.0, 9.0)
#: Number of ghost arms :func:`draw_path` draws between the start and the end.
DEFAULT_GHOSTS = 4
#: Spacing of the samples of a drawn end-effector trace (arm motion, as a fraction of the
#: world's diagonal: worlds come in any units).
TRACE_SPACING = 0.0025
#: Most samples in a drawn end-effector trace.
TRACE_MAX_SAMPLES = 4000

#: Resolution of written PNG figures (dots per inch) and their size (inches).
PNG_DPI = 150
PNG_SIZE = (6.0, 6.4)
#: Size of each experiment plot (inches).
EXPERIMENT_PLOT_SIZE = (5.0, 4.2)
#: Size of one panel of an example-trees figure (inches).
EXAMPLE_PANEL_SIZE = (4.2, 4.9)
#: Animation defaults: frames per second, arm motion between frames (fraction of the world's
#: diagonal), frame cap, resolution (dots per inch) and size (inches).
GIF_FPS = 20
GIF_SPACING = 0.01
GIF_MAX_FRAMES = 120
GIF_DPI = 80
GIF_SIZE = (5.0, 5.0)
#: Colours in a GIF's shared palette, and the height (pixels) of the band each style colour
#: gets in the image the palette is built from.
GIF_COLORS = 96
PALETTE_BAND = 8

#: Suffixes :func:`save_animation` writes.
ANIMATION_SUFFIXES = (".gif", ".mp4")


# ---------------------------------------------------------------------- data (no matplotlib)
@dataclass(frozen=True, eq=False)
class MotionFrames:
    """A path's continuous motion sampled evenly in workspace motion.

    Attributes
    ----------
    configs
        Sampled configurations ``(F, n)`` (radians); the first is the path's start, the last
        its end.
    s
        Arc-length parameter of each sample ``(F,)``: the summed displacement bound from the
        start (workspace units; see :meth:`planner.core.motion_check.MotionChecker.displacement_bound`).
    waypoint_s
        Arc-length parameter of each waypoint of the path ``(N,)``.
    """

    configs: np.ndarray
    s: np.ndarray
    waypoint_s: np.ndarray

    def __len__(self) -> int:
        return len(self.configs)


def motion_frames(problem: Problem, path: np.ndarray, spacing: float,
                  max_samples: int | None = None) -> MotionFrames:
    """Sample the motion along ``path`` every ``spacing`` workspace units of arm motion.

    Parameters
    ----------
    problem
        The problem (its arm and motion checker).
    path
        Waypoints ``(N, n)`` (radians), ``N >= 1``.
    spacing
        Target displacement bound between consecutive samples (workspace units): no arm point
        moves more than this from one sample to the next.
    max_samples
        Cap on the number of samples; when the motion is long the spacing grows to fit.

    Returns
    -------
    MotionFrames
        At least one sample; two or more when the path moves.
    """
    if not spacing > 0.0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    if max_samples is not None and max_samples < 2:
        raise ValueError(f"max_samples must be at least 2, got {max_samples}")
    path = problem.arm.check_config_shape(path)
    if len(path) == 1:
        return MotionFrames(path.copy(), np.zeros(1), np.zeros(1))
    bound = problem.motion.displacement_bound(path[:-1], path[1:])
    cum = np.concatenate(([0.0], np.cumsum(bound)))
    total = float(cum[-1])
    if total == 0.0:
        return MotionFrames(path[:1].copy(), np.zeros(1), cum)
    count = math.ceil(total / spacing) + 1
    if max_samples is not None:
        count = min(count, max_samples)
    s = np.linspace(0.0, total, count)
    seg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(bound) - 1)
    seg_len = bound[seg]
    t = np.divide(s - cum[seg], seg_len, out=np.ones_like(s), where=seg_len > 0.0)
    configs = interpolate(problem.arm, path[seg], path[seg + 1], np.clip(t, 0.0, 1.0))
    return MotionFrames(configs, s, cum)


class PointState(IntEnum):
    """How far an inspection point has been seen along a path, for colouring it."""

    #: Not seen yet.
    UNSEEN = 0
    #: In the camera's view while moving between waypoints, but from no waypoint yet: the
    #: independent checker (:func:`planner.core.pathcheck.check_path`) does not count it.
    IN_MOTION = 1
    #: Seen from a waypoint: counted in the path's coverage.
    AT_WAYPOINT = 2


@dataclass(frozen=True, eq=False)
class FirstSeen:
    """Arc-length parameter (see :class:`MotionFrames`) at which each point is first seen.

    Attributes
    ----------
    waypoint
        ``(P,)``: first waypoint that sees the point (``inf`` if none) - what the checker counts.
    motion
        ``(P,)``: first frame or waypoint that sees the point (``inf`` if none); never later
        than ``waypoint``.
    """

    waypoint: np.ndarray
    motion: np.ndarray

    def states(self, s: np.ndarray | float) -> np.ndarray:
        """:class:`PointState` values ``(..., P)`` of every point at arc lengths ``s``."""
        s = np.asarray(s, dtype=float)[..., None]
        out = np.where(self.motion <= s, PointState.IN_MOTION, PointState.UNSEEN)
        return np.where(self.waypoint <= s, PointState.AT_WAYPOINT, out).astype(np.int8)


def first_seen(problem: Problem, path: np.ndarray, frames: MotionFrames) -> FirstSeen:
    """When each inspection point is first seen along the motion of ``path``.

    The camera is evaluated in one batched :meth:`planner.core.visibility.Visibility.seen` call at
    every frame and every waypoint. Waypoints are what the independent checker counts; frames
    add what the camera sweeps over while moving between them.
    """
    path = problem.arm.check_config_shape(path)
    if problem.n_points == 0:
        return FirstSeen(np.zeros(0), np.zeros(0))
    seen = problem.visibility.seen(np.concatenate((path, frames.configs)))
    s = np.concatenate((frames.waypoint_s, frames.s))
    first = np.where(seen, s[:, None], np.inf)
    return FirstSeen(waypoint=first[: len(path)].min(axis=0), motion=first.min(axis=0))


def world_diagonal(problem: Problem) -> float:
    """Length of the diagonal of the world bounds (workspace units): the scale of a picture."""
    width, height = problem.world.size
    return math.hypot(width, height)


# ---------------------------------------------------------------------- drawing onto an Axes
def style_axes(ax: Axes, problem: Problem) -> None:
    """Equal aspect, the world bounds plus a margin as limits, labelled axes."""
    xmin, ymin, xmax, ymax = problem.world.bounds
    pad = VIEW_MARGIN * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def draw_world(ax: Axes, problem: Problem, states: np.ndarray | None = None,
               points: bool = True) -> dict[str, Any]:
    """Draw the bounds, the obstacles and the inspection points, and style the axes.

    Parameters
    ----------
    ax
        Target axes.
    problem
        The problem to draw.
    states
        Optional :class:`PointState` per point ``(P,)`` (default: all unseen); see
        :func:`point_colors` for how each state is drawn.
    points
        Whether to draw the inspection points.

    Returns
    -------
    dict
        The artists: ``"bounds"``, ``"obstacles"`` (list) and ``"points"`` (a scatter, or
        ``None``); an animation recolours the scatter with :func:`set_point_states`.
    """
    from matplotlib.patches import Polygon, Rectangle

    world = problem.world
    xmin, ymin, xmax, ymax = world.bounds
    bounds = Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, edgecolor="black",
                       linewidth=1.0, zorder=1)
    ax.add_patch(bounds)
    obstacles = []
    for i, ring in enumerate(world.obstacles):
        patch = Polygon(ring, closed=True, facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                        linewidth=0.8, zorder=2, label="obstacle" if i == 0 else None)
        ax.add_patch(patch)
        obstacles.append(patch)
    scatter = None
    if points and problem.n_points:
        pts = problem.inspection.points
        scatter = ax.scatter(pts[:, 0], pts[:, 1], s=22, linewidths=0.9, zorder=6)
        set_point_states(scatter, np.zeros(len(pts), np.int8) if states is None else states)
    style_axes(ax, problem)
    return {"bounds": bounds, "obstacles": obstacles, "points": scatter}


#: Face and edge colour of an inspection point in each :class:`PointState`.
POINT_STYLE = {
    PointState.UNSEEN: (UNSEEN_COLOR, "white"),
    PointState.IN_MOTION: ("white", SEEN_COLOR),
    PointState.AT_WAYPOINT: (SEEN_COLOR, "white"),
}
#: Legend text of each :class:`PointState`.
POINT_LABELS = {
    PointState.UNSEEN: "point not seen",
    PointState.IN_MOTION: "point seen in motion only",
    PointState.AT_WAYPOINT: "point seen (at a waypoint)",
}


def point_colors(states: np.ndarray) -> tuple[list[str], list[str]]:
    """Face and edge colours of points in the given :class:`PointState` values ``(P,)``."""
    styles = [POINT_STYLE[PointState(int(v))] for v in np.asarray(states)]
    return [f for f, _ in styles], [e for _, e in styles]


def set_point_states(scatter: Any, states: np.ndarray) -> None:
    """Recolour the inspection-point scatter drawn by :func:`draw_world`."""
    face, edge = point_colors(states)
    scatter.set_facecolors(face)
    scatter.set_edgecolors(edge)


class ArmDrawing:
    """The artists of one drawn arm; :meth:`set_config` moves them (for animations)."""

    def __init__(self, ax: Axes, arm: Arm, q: np.ndarray, *, color: str, alpha: float,
                 linewidth: float, joints: bool, camera: bool, cone_radius: float,
                 clip_box: tuple[float, float, float, float] | None, zorder: float,
                 label: str | None) -> None:
        from matplotlib.patches import Rectangle, Wedge

        self.arm = arm
        self.cone_radius = cone_radius
        (self.links,) = ax.plot([], [], color=color, alpha=alpha, linewidth=linewidth,
                                solid_capstyle="round", zorder=zorder, label=label)
        self.joints = None
        if joints:
            (self.joints,) = ax.plot([], [], linestyle="none", marker="o", markersize=3.2,
                                     markerfacecolor="white", markeredgecolor=color,
                                     markeredgewidth=0.9, alpha=alpha, zorder=zorder + 0.1)
        self.cone = None
        if camera:
            self.cone = Wedge((0.0, 0.0), cone_radius, 0.0, 1.0, facecolor=CONE_COLOR,
                              edgecolor=CONE_EDGE, linewidth=0.6, alpha=0.45, zorder=zorder - 0.5)
            ax.add_patch(self.cone)
            if clip_box is not None:
                xmin, ymin, xmax, ymax = clip_box
                self.cone.set_clip_path(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin,
                                                  transform=ax.transData))
        self.set_config(q)

    def set_config(self, q: np.ndarray) -> None:
        """Move the arm (and its camera cone) to configuration ``q`` ``(n,)`` (radians)."""
        pts = self.arm.joint_positions(np.asarray(q, dtype=float))
        self.links.set_data(pts[:, 0], pts[:, 1])
        if self.joints is not None:
            self.joints.set_data(pts[:-1, 0], pts[:-1, 1])
        if self.cone is not None:
            heading = math.degrees(float(self.arm.heading(q)))
            half = math.degrees(0.5 * self.arm.fov)
            self.cone.set_center((float(pts[-1, 0]), float(pts[-1, 1])))
            self.cone.set_radius(self.cone_radius)
            self.cone.set_theta1(heading - half)
            self.cone.set_theta2(heading + half)

    def artists(self) -> list[Any]:
        """Every matplotlib artist of this arm."""
        return [a for a in (self.links, self.joints, self.cone) if a is not None]


def camera_radius(arm: Arm, world_bounds: tuple[float, float, float, float] | None) -> float:
    """Radius to draw the camera cone with: the range, or (unlimited range) the world's diagonal."""
    if arm.range is not None:
        return float(arm.range)
    if world_bounds is None:
        return 2.0 * arm.reach
    xmin, ymin, xmax, ymax = world_bounds
    return 2.0 * math.hypot(xmax - xmin, ymax - ymin)


def draw_arm(ax: Axes, arm: Arm, q: np.ndarray, *, color: str = ARM_COLOR, alpha: float = 1.0,
             linewidth: float = 2.2, joints: bool = True, camera: bool = False,
             world_bounds: tuple[float, float, float, float] | None = None, zorder: float = 5,
             label: str | None = None) -> ArmDrawing:
    """Draw an arm at configuration ``q`` ``(n,)``: links, joints and optionally its camera cone.

    The cone spans the field of view out to the camera range; with an unlimited range it is
    drawn long enough to leave the world and clipped to ``world_bounds`` (when given).
    Obstacles do not cut the drawn cone; which points are actually seen is shown by their
    colour (see :func:`draw_world`).
    """
    return ArmDrawing(ax, arm, q, color=color, alpha=alpha, linewidth=linewidth, joints=joints,
                      camera=camera, cone_radius=camera_radius(arm, world_bounds),
                      clip_box=world_bounds, zorder=zorder, label=label)


def draw_tree(ax: Axes, arm: Arm, tree: Tree, edges: bool = False, *, color: str = TREE_COLORS[0],
              size: float | None = None, alpha: float = 0.7, label: str | None = None) -> list[Any]:
    """Draw a search tree as its vertices' end-effector positions (and optionally its edges).

    Edges are drawn as straight segments between end-effector positions; the arm's real
    motion between two vertices bends (see the module docstring). ``size`` is the marker area
    (points squared); by default it shrinks as the tree grows so big trees do not turn into
    a blot.
    """
    from matplotlib.collections import LineCollection

    if len(tree) == 0:
        return []
    ee = arm.end_effector(np.asarray(tree.configs, dtype=float))
    if size is None:
        size = float(np.clip(TREE_MARKER_BUDGET / len(tree), *TREE_MARKER_RANGE))
    out: list[Any] = []
    if edges:
        parents = np.asarray(tree.parents)
        child = np.nonzero(parents >= 0)[0]
        if len(child):
            segs = np.stack((ee[parents[child]], ee[child]), axis=1)
            lines = LineCollection(segs, colors=color, linewidths=0.4, alpha=0.5 * alpha, zorder=3)
            ax.add_collection(lines)
            out.append(lines)
    out.append(ax.scatter(ee[:, 0], ee[:, 1], s=size, c=color, alpha=alpha, linewidths=0,
                          zorder=3, label=label))
    return out


def draw_path(ax: Axes, problem: Problem, path: np.ndarray, *, ghosts: int = DEFAULT_GHOSTS,
              color: str = TRACE_COLOR, arm_color: str = ARM_COLOR, camera: bool = False,
              label: str | None = "end-effector path") -> dict[str, Any]:
    """Draw a path: the end-effector trace of its continuous motion, ghost arms and the end arm.

    Parameters
    ----------
    ghosts
        Number of faint arms drawn at evenly spaced points of the motion, strictly between
        its start and its end.
    camera
        Whether to draw the camera cone of the end arm.

    Returns
    -------
    dict
        ``"trace"`` (a line), ``"ghosts"`` (list of :class:`ArmDrawing`), ``"end"`` (one).
    """
    frames = motion_frames(problem, path, TRACE_SPACING * world_diagonal(problem),
                           TRACE_MAX_SAMPLES)
    ee = problem.arm.end_effector(frames.configs)
    (trace,) = ax.plot(ee[:, 0], ee[:, 1], color=color, linewidth=1.6, zorder=4, label=label)
    drawn = []
    if len(frames) > 1 and ghosts > 0:
        picks = np.linspace(0, len(frames) - 1, ghosts + 2).round().astype(int)[1:-1]
        for i, k in enumerate(picks):
            drawn.append(draw_arm(ax, problem.arm, frames.configs[k], color=arm_color,
                                  alpha=GHOST_ALPHA, linewidth=1.6, joints=False, zorder=4.5,
                                  label="arm along the path" if i == 0 else None))
    end = draw_arm(ax, problem.arm, frames.configs[-1], color=arm_color, camera=camera,
                   world_bounds=problem.world.bounds, label="arm at the end")
    return {"trace": trace, "ghosts": drawn, "end": end}


def draw_start_goal(ax: Axes, problem: Problem, *, start_arm: bool = True,
                    goal_arm: bool = False) -> list[Any]:
    """Mark the start (end-effector position, optionally the arm) and the goal.

    The goal is drawn as its position with its tolerance circle; ``goal_arm`` also draws the
    goal configuration (dashed) when the goal was given as one.
    """
    from matplotlib.patches import Circle

    arm = problem.arm
    out: list[Any] = []
    if start_arm:
        out.extend(draw_arm(ax, arm, problem.start, color=START_COLOR, alpha=0.55, linewidth=1.6,
                            joints=False, zorder=4.6, label="arm at the start").artists())
    ee = arm.end_effector(problem.start)
    out.extend(ax.plot(*ee, linestyle="none", marker="o", markersize=6, color=START_COLOR,
                       markeredgecolor="white", zorder=7, label="start"))
    out.extend(ax.plot(*arm.base, linestyle="none", marker="s", markersize=6, color=BASE_COLOR,
                       zorder=7))
    goal = problem.goal
    if goal is not None:
        if goal_arm and goal.config is not None:
            drawing = draw_arm(ax, arm, goal.config, color=GOAL_COLOR, alpha=0.8, linewidth=1.4,
                               joints=False, zorder=4.6)
            drawing.links.set_linestyle("--")
            out.extend(drawing.artists())
        circle = Circle(tuple(goal.position), goal.tolerance, fill=False, edgecolor=GOAL_COLOR,
                        linewidth=1.0, zorder=7)
        ax.add_patch(circle)
        out.append(circle)
        out.extend(ax.plot(*goal.position, linestyle="none", marker="*", markersize=12,
                           color=GOAL_COLOR, markeredgecolor="white", markeredgewidth=0.6,
                           zorder=8, label=f"goal (tolerance {goal.tolerance:g})"))
    return out


def add_legend(ax: Axes, problem: Problem, states: np.ndarray | None = None, ncol: int = 3) -> Any:
    """A legend below the axes.

    On inspection problems it has one entry per :class:`PointState` present in ``states``
    (just "inspection point" when ``states`` is ``None``).
    """
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    if problem.n_points:
        if states is None:
            present = {PointState.UNSEEN: "inspection point"}
        else:
            present = {st: POINT_LABELS[st] for st in PointState if (np.asarray(states) == st).any()}
        for st, text in present.items():
            face, edge = POINT_STYLE[st]
            handles.append(Line2D([], [], linestyle="none", marker="o", markersize=5,
                                  markerfacecolor=face, markeredgecolor=edge, markeredgewidth=0.9))
            labels.append(text)
    return ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=ncol,
                     frameon=False, fontsize="small", handlelength=1.6, columnspacing=1.2)


def plan_title(problem: Problem, result: PlanResult, coverage: float | None) -> str:
    """One-line figure title: problem, planner, outcome, cost, time (and coverage).

    The cost is recomputed from the path (the problem's cost metric), not taken from the planner.
    """
    parts = [f"{problem.name}: {result.planner or 'planner'}", result.status.value]
    if len(result.path) > 1:
        cost = problem.path_cost(result.path)
        parts.append((f"cost {cost:.0f}" if cost >= 1000 else f"cost {cost:.4g}") + f" ({problem.cost_metric.value})")
    parts.append(f"{result.time_s:.2f} s")
    if coverage is not None:
        parts.append(f"coverage {coverage:.0%}")
    return ", ".join(parts)


# ---------------------------------------------------------------------- experiment plots
def draw_success_vs_time(ax: Axes, curves: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Success rate (fraction of runs solved) within a time limit, one step curve per setting.

    ``curves`` maps a setting label to ``(times_s, rate)`` arrays of equal length.
    """
    for i, (label, (t, rate)) in enumerate(curves.items()):
        ax.step(t, rate, where="post", color=SERIES_COLORS[i % len(SERIES_COLORS)], label=label,
                linewidth=1.5)
    ax.set_xscale("log")
    _time_limits(ax, [t for t, _ in curves.values()])
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("time limit (s)")
    ax.set_ylabel("success rate")
    ax.grid(True, which="major", linewidth=0.4, alpha=0.5)
    _legend(ax)


def draw_cost_vs_time(ax: Axes,
                      curves: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
                      ) -> None:
    """Median and interquartile band of the cost of the runs solved within a time limit.

    ``curves`` maps a setting label to ``(times_s, median, q25, q75)``; ``nan`` where no run
    has been solved yet.
    """
    for i, (label, (t, med, lo, hi)) in enumerate(curves.items()):
        colour = SERIES_COLORS[i % len(SERIES_COLORS)]
        ax.step(t, med, where="post", color=colour, label=label, linewidth=1.5)
        ax.fill_between(t, lo, hi, step="post", color=colour, alpha=0.15, linewidth=0)
    ax.set_xscale("log")
    _time_limits(ax, [t for t, *_ in curves.values()])
    if not any(np.isfinite(med).any() for _, med, _, _ in curves.values()):
        _no_data(ax)
    ax.set_xlabel("time limit (s)")
    ax.set_ylabel("cost of runs solved: median, IQR")
    ax.grid(True, which="major", linewidth=0.4, alpha=0.5)
    _legend(ax)


def draw_time_vs_cost(ax: Axes, points: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Scatter of planning time against path cost of the solved runs, one colour per setting."""
    for i, (label, (t, cost)) in enumerate(points.items()):
        ax.scatter(t, cost, s=12, color=SERIES_COLORS[i % len(SERIES_COLORS)], alpha=0.7,
                   linewidths=0, label=label)
    if any(len(t) for t, _ in points.values()):
        ax.set_xscale("log")
    else:
        _no_data(ax)
    ax.set_xlabel("planning time (s)")
    ax.set_ylabel("path cost (joints metric)")
    ax.grid(True, which="major", linewidth=0.4, alpha=0.5)
    _legend(ax)


def draw_band_over_time(ax: Axes, curves: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                        ylabel: str) -> None:
    """Median over seeds and inter-quartile band of an anytime quantity against time.

    ``curves`` maps a setting label to ``(times_s, median, q25, q75)``; ``nan`` where no run
    has a value yet. The time axis is linear (anytime runs are compared at the same instants).
    """
    for i, (label, (t, med, lo, hi)) in enumerate(curves.items()):
        colour = SERIES_COLORS[i % len(SERIES_COLORS)]
        ax.step(t, med, where="post", color=colour, label=label, linewidth=1.5)
        ax.fill_between(t, lo, hi, step="post", color=colour, alpha=0.18, linewidth=0)
    if not any(np.isfinite(med).any() for _, med, _, _ in curves.values()):
        _no_data(ax)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", linewidth=0.4, alpha=0.5)
    _legend(ax)


def _time_limits(ax: Axes, times: list[np.ndarray]) -> None:
    """x limits spanning the curves' time axes (curves of only ``nan`` set no data limits)."""
    t = np.concatenate([np.asarray(v, float) for v in times]) if times else np.zeros(0)
    t = t[np.isfinite(t) & (t > 0)]
    if len(t) and t.max() > t.min():
        ax.set_xlim(t.min(), t.max())


def _no_data(ax: Axes) -> None:
    ax.text(0.5, 0.5, "no successful runs", transform=ax.transAxes, ha="center", va="center",
            color="#666666")


def _legend(ax: Axes) -> None:
    """Legend below the axes, clear of the data."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.2),
                  ncol=2, handlelength=1.6, columnspacing=1.2)


# ---------------------------------------------------------------------- figures and files
def new_figure(size: tuple[float, float]) -> Figure:
    """A figure on the Agg canvas (no pyplot, no GUI backend, safe in worker processes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, out_path: str | Path, dpi: float = PNG_DPI) -> None:
    """Write a figure atomically; the format follows the suffix of ``out_path``."""
    out_path = Path(out_path)
    fmt = out_path.suffix.lstrip(".").lower() or "png"
    with atomic_output(out_path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight", pad_inches=0.05)


def plan_figure(problem: Problem, result: PlanResult, *, tree_edges: bool = False,
                ghosts: int = DEFAULT_GHOSTS) -> Figure:
    """The figure of a planning result: world, tree(s), path, start and goal, legend, title."""
    fig = new_figure(PNG_SIZE)
    ax = fig.add_subplot()
    path = np.asarray(result.path, dtype=float)
    has_path = len(path) > 0
    coverage, states = None, None
    if problem.n_points:
        states = np.zeros(problem.n_points, np.int8)
        if has_path:
            frames = motion_frames(problem, path, TRACE_SPACING * world_diagonal(problem),
                                   TRACE_MAX_SAMPLES)
            states = first_seen(problem, path, frames).states(frames.s[-1])
        # the checker's coverage: points seen from some waypoint
        coverage = float((states == PointState.AT_WAYPOINT).mean())
    draw_world(ax, problem, states=states)
    for i, tree in enumerate(result.trees):
        name = "tree" if len(result.trees) == 1 else ("start tree", "goal tree")[min(i, 1)]
        draw_tree(ax, problem.arm, tree, edges=tree_edges,
                  color=TREE_COLORS[min(i, len(TREE_COLORS) - 1)], label=f"{name} (end effector)")
    draw_start_goal(ax, problem)
    if has_path:
        draw_path(ax, problem, path, ghosts=ghosts, camera=problem.n_points > 0)
    ax.set_title(plan_title(problem, result, coverage), fontsize="medium")
    add_legend(ax, problem, states)
    return fig


def save_plan_png(problem: Problem, result: PlanResult, out_path: str | Path, *,
                  tree_edges: bool = False, dpi: float = PNG_DPI) -> None:
    """Write the picture of a planning result (see :func:`plan_figure`) atomically."""
    save_figure(plan_figure(problem, result, tree_edges=tree_edges), out_path, dpi=dpi)


def _check_animation_target(out_path: str | Path) -> str:
    """The suffix of an animation file we can write; :class:`InputError` otherwise."""
    from matplotlib import animation

    suffix = Path(out_path).suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise InputError(out_path, "", f"unsupported animation format {suffix or '(no suffix)'}; "
                         f"use one of {', '.join(ANIMATION_SUFFIXES)}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise InputError(out_path, "", "writing MP4 needs ffmpeg, which was not found; "
                         "write a .gif instead")
    return suffix


class _Animation:
    """The figure of an animation and the artists that change from frame to frame."""

    def __init__(self, problem: Problem, path: np.ndarray, frames: MotionFrames, dpi: float) -> None:
        self.problem, self.frames = problem, frames
        self.states = (first_seen(problem, path, frames).states(frames.s) if problem.n_points
                       else None)
        self.ee = problem.arm.end_effector(frames.configs)
        self.fig = fig = new_figure(GIF_SIZE)
        fig.set_dpi(dpi)
        ax = fig.add_subplot()
        self.points = draw_world(ax, problem)["points"]
        draw_start_goal(ax, problem, start_arm=False)
        (self.trace,) = ax.plot([], [], color=TRACE_COLOR, linewidth=1.4, zorder=4)
        self.arm = draw_arm(ax, problem.arm, frames.configs[0], camera=True,
                            world_bounds=problem.world.bounds)
        self.title = ax.set_title(problem.name, fontsize="medium")
        # lay the figure out once; everything that moves stays inside the axes
        fig.canvas.draw()
        fig.set_layout_engine(None)
        self.moving = [self.trace, *self.arm.artists(), self.title]
        if self.points is not None:
            self.moving.append(self.points)

    def update(self, k: int) -> None:
        """Set every moving artist to frame ``k``."""
        self.arm.set_config(self.frames.configs[k])
        self.trace.set_data(self.ee[: k + 1, 0], self.ee[: k + 1, 1])
        text = f"{self.problem.name}: {k / max(len(self.frames) - 1, 1):.0%} of the motion"
        if self.states is not None:
            set_point_states(self.points, self.states[k])
            counted = int((self.states[k] == PointState.AT_WAYPOINT).sum())
            text += f", seen {counted}/{self.problem.n_points}"
        self.title.set_text(text)

    def palette_image(self) -> np.ndarray:
        """RGB image holding every colour of the animation, to build the GIF's palette from.

        The first and last frames, plus a band of each style colour: small markers (the goal
        star) would otherwise lose their colour to the big areas in the palette.
        """
        from matplotlib.colors import to_rgb

        canvas = self.fig.canvas
        rendered = []
        for k in (0, len(self.frames) - 1):
            self.update(k)
            canvas.draw()
            rendered.append(np.array(canvas.buffer_rgba())[..., :3])
        width = rendered[0].shape[1]
        for colour in STYLE_COLORS:
            rgb = np.round(255 * np.array(to_rgb(colour))).astype(np.uint8)
            rendered.append(np.broadcast_to(rgb, (PALETTE_BAND, width, 3)))
        return np.vstack(rendered)

    def blit_frames(self) -> Iterator[np.ndarray]:
        """Yield frame ``k = 0, 1, ...`` as RGBA ``(H, W, 4)``, blitting the moving artists.

        The static background is drawn once and restored for every frame.
        """
        canvas = self.fig.canvas
        for artist in self.moving:
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(self.fig.bbox)
        for k in range(len(self.frames)):
            canvas.restore_region(background)
            self.update(k)
            for artist in self.moving:
                self.fig.draw_artist(artist)
            yield np.array(canvas.buffer_rgba())


def _write_gif(anim: _Animation, out_path: Path, fps: float) -> None:
    """Write the frames as a GIF with one shared palette (fast to encode, small file)."""
    from PIL import Image  # Pillow ships with matplotlib

    palette = Image.fromarray(anim.palette_image()).quantize(colors=GIF_COLORS,
                                                            method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(rgba[..., :3]).quantize(palette=palette, dither=Image.Dither.NONE)
              for rgba in anim.blit_frames()]
    images[0].save(out_path, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000.0 / fps), loop=0)


def save_animation(problem: Problem, path: np.ndarray, out_path: str | Path, *,
                   fps: float = GIF_FPS, spacing: float | None = None,
                   max_frames: int = GIF_MAX_FRAMES, dpi: float = GIF_DPI) -> int:
    """Write an animation of the interpolated motion along ``path`` atomically.

    Frames are evenly spaced in workspace motion (:func:`motion_frames`, at most ``max_frames``
    of them, ``spacing`` apart when that fits). Each frame shows the arm with its camera
    cone and the end-effector trace so far. Inspection points change colour when first seen
    (:func:`first_seen`, :class:`PointState`): a ring once the camera has swept over them, filled
    once a waypoint passed so far sees them (what the checker's coverage counts, and the count
    in the title).

    Parameters
    ----------
    path
        Waypoints ``(N, n)`` (radians).
    out_path
        ``.gif`` (written with Pillow) or ``.mp4`` (needs ffmpeg).
    fps
        Frames per second.
    spacing, max_frames
        Arm motion between frames (workspace units; default :data:`GIF_SPACING` of the world's
        diagonal) and the most frames written.
    dpi
        Pixels per inch of the :data:`GIF_SIZE` figure.

    Returns
    -------
    int
        Number of frames written.

    Raises
    ------
    InputError
        ``out_path`` is neither ``.gif`` nor ``.mp4``, or it is ``.mp4`` and ffmpeg is missing.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    suffix = _check_animation_target(out_path)
    path = problem.arm.check_config_shape(path)
    if spacing is None:
        spacing = GIF_SPACING * world_diagonal(problem)
    anim = _Animation(problem, path, motion_frames(problem, path, spacing, max_frames), dpi)
    with atomic_output(out_path) as tmp:
        if suffix == ".gif":
            _write_gif(anim, tmp, fps)
        else:
            from matplotlib import animation

            writer = animation.FFMpegWriter(fps=fps)
            with writer.saving(anim.fig, str(tmp), dpi):
                for k in range(len(anim.frames)):
                    anim.update(k)
                    writer.grab_frame()
    return len(anim.frames)


def save_problem_png(problem: Problem, out_path: str | Path, dpi: float = PNG_DPI) -> None:
    """Write a picture of a problem alone (world, points, start arm and goal) atomically."""
    fig = new_figure(PNG_SIZE)
    ax = fig.add_subplot()
    draw_world(ax, problem)
    draw_start_goal(ax, problem, goal_arm=True)
    ax.set_title(problem.name, fontsize="medium")
    add_legend(ax, problem)
    save_figure(fig, out_path, dpi=dpi)


def save_experiment_plots(out_prefix: str | Path, success: Mapping[str, Any],
                          cost: Mapping[str, Any], scatter: Mapping[str, Any],
                          title: str = "") -> list[Path]:
    """Write the three experiment plots ``<prefix>success_vs_time.png`` etc.; returns their paths."""
    prefix = str(out_prefix)
    out = []
    for name, draw, data in (("success_vs_time", draw_success_vs_time, success),
                             ("cost_vs_time", draw_cost_vs_time, cost),
                             ("time_vs_cost", draw_time_vs_cost, scatter)):
        fig = new_figure(EXPERIMENT_PLOT_SIZE)
        ax = fig.add_subplot()
        draw(ax, data)
        if title:
            ax.set_title(title, fontsize="medium")
        path = Path(f"{prefix}{name}.png")
        save_figure(fig, path)
        out.append(path)
    return out


def save_progress_plots(out_prefix: str | Path, curves: Mapping[str, Any], title: str = "") -> list[Path]:
    """Write ``<prefix>coverage_over_time.png`` and ``<prefix>cost_over_time.png``.

    ``curves`` maps a setting label to ``(times_s, coverage_band, cost_band)``, each band a
    ``(median, q25, q75)`` triple over seeds (see :func:`planner.app.experiments.progress_curves`).
    """
    out = []
    for name, pick, ylabel in (("coverage_over_time", 1, "coverage of the best path: median, IQR"),
                               ("cost_over_time", 2, "cost of the best path: median, IQR")):
        fig = new_figure(EXPERIMENT_PLOT_SIZE)
        ax = fig.add_subplot()
        draw_band_over_time(ax, {k: (v[0], *v[pick]) for k, v in curves.items()}, ylabel)
        if pick == 1:
            ax.set_ylim(-0.02, 1.02)
        if title:
            ax.set_title(title, fontsize="medium")
        path = Path(f"{out_prefix}{name}.png")
        save_figure(fig, path)
        out.append(path)
    return out


def _path_states(problem: Problem, paths: list[np.ndarray]) -> np.ndarray | None:
    """Point states seen along any of ``paths`` (the best state over the paths); ``None`` without points."""
    if not problem.n_points:
        return None
    states = np.zeros(problem.n_points, np.int8)
    for path in paths:
        if len(path):
            frames = motion_frames(problem, path, TRACE_SPACING * world_diagonal(problem),
                                   TRACE_MAX_SAMPLES)
            states = np.maximum(states, first_seen(problem, path, frames).states(frames.s[-1]))
    return states


def draw_run_panel(ax: Axes, problem: Problem, path: np.ndarray, trees: tuple[Tree, ...],
                   title: str) -> np.ndarray | None:
    """One run on ``ax``: world (points by state), trees, start and goal, path; returns the states."""
    states = _path_states(problem, [path])
    draw_world(ax, problem, states=states)
    for i, tree in enumerate(trees):
        name = "tree" if len(trees) == 1 else ("start tree", "goal tree")[min(i, 1)]
        draw_tree(ax, problem.arm, tree, edges=True, color=TREE_COLORS[min(i, len(TREE_COLORS) - 1)],
                  label=f"{name} (end effector)")
    draw_start_goal(ax, problem)
    if len(path):
        draw_path(ax, problem, path, ghosts=2, camera=problem.n_points > 0)
    ax.set_title(title, fontsize="small")
    return states


def save_example_trees(problem: Problem, panels: list[tuple[Mapping[str, Any], np.ndarray, tuple[Tree, ...]]],
                       out_path: str | Path, title: str = "") -> None:
    """Write one figure of a few runs side by side: each run's trees and path.

    ``panels`` holds ``(record, path, trees)`` per run (see
    :func:`planner.app.experiments.load_example`); the panel title gives the seed and the
    checker's verdict and cost from the record.
    """
    fig = new_figure((EXAMPLE_PANEL_SIZE[0] * len(panels), EXAMPLE_PANEL_SIZE[1]))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    all_states = []
    for ax, (record, path, trees) in zip(axes, panels):
        verdict = "success" if record.get("success") else str(record.get("status"))
        cost = record.get("cost")
        text = f"seed {record['seed']}: {verdict}" + ("" if cost is None else f", cost {cost:.4g}")
        all_states.append(draw_run_panel(ax, problem, np.asarray(path, float), trees, text))
    states = None if all_states[0] is None else np.concatenate(all_states)
    handles, labels = axes[0].get_legend_handles_labels()
    add_legend(axes[0], problem, states, ncol=4)
    legend = axes[0].get_legend()
    if legend is not None:  # one legend for the whole figure, below the panels
        handles, labels = legend.legend_handles, [t.get_text() for t in legend.get_texts()]
        legend.remove()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)), frameon=False,
                   fontsize="small", handlelength=1.6, columnspacing=1.2)
    if title:
        fig.suptitle(title, fontsize="medium")
    save_figure(fig, out_path)


def show_figure(problem: Problem, paths: list[tuple[str, np.ndarray]], *, ghosts: int = DEFAULT_GHOSTS) -> Figure:
    """The problem with one or more paths, each in its own colour; points coloured by whether
    some path sees them (at a waypoint, or only in motion)."""
    fig = new_figure(PNG_SIZE)
    ax = fig.add_subplot()
    arrays = [np.asarray(p, dtype=float) for _, p in paths]
    states = _path_states(problem, arrays)
    draw_world(ax, problem, states=states)
    draw_start_goal(ax, problem, goal_arm=not paths)
    for i, ((label, _), path) in enumerate(zip(paths, arrays)):
        colour = SERIES_COLORS[i % len(SERIES_COLORS)] if len(paths) > 1 else TRACE_COLOR
        arm_colour = SERIES_COLORS[i % len(SERIES_COLORS)] if len(paths) > 1 else ARM_COLOR
        drawn = draw_path(ax, problem, path, ghosts=ghosts if len(paths) == 1 else 0, color=colour,
                          arm_color=arm_colour, camera=problem.n_points > 0 and len(paths) == 1,
                          label=label)
        if len(paths) > 1:
            drawn["end"].links.set_label(None)
    title = problem.name
    if states is not None:
        title += f": {int((states == PointState.AT_WAYPOINT).sum())}/{problem.n_points} points seen"
    ax.set_title(title, fontsize="medium")
    add_legend(ax, problem, states, ncol=2)
    return fig


__all__ = [
    "MotionFrames", "draw_arm", "draw_cost_vs_time", "draw_path", "draw_start_goal",
    "draw_success_vs_time", "draw_time_vs_cost", "draw_tree", "draw_world", "first_seen",
    "motion_frames", "plan_figure", "save_animation", "save_example_trees", "save_experiment_plots",
    "save_plan_png", "save_problem_png", "save_progress_plots", "show_figure",
]
