"""Regenerate the bundled problems in ``problems/`` (deterministic).

Usage: ``python scripts/make_problems.py [--out problems]``; ``--iris-seeds 7 11`` writes only
iris-like scenes with those obstacle seeds instead (``iris_like_seed7.json``, ...).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
from pathlib import Path

import numpy as np

from planner.core.arm import Arm
from planner.core.metrics import Metric
from planner.core.motion_check import MotionOptions
from planner.core.problem import Goal, Inspection, Problem
from planner.core.validity import ArmValidity
from planner.core.world import World
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import problem_to_dict
from planner.inspection.coverage import COUNT_SLACK
from planner.inspection.viewable import ViewableOptions, estimate_viewable

#: The seed's room: a 20-unit-thick U-shaped wall, outer box [80, 220]^2, room [100, 200]^2,
#: open at the bottom between ``gap[0]`` and ``gap[1]``.
ROOM_OUTER, ROOM_INNER = (80.0, 220.0), (100.0, 200.0)
#: Course-compatible bounds of a 300 x 300 world: [0, 299]^2.
ROOM_BOUNDS = (0.0, 0.0, 299.0, 299.0)
ROOM_START = np.array([0.78, -0.78, 0.0, 0.0])


def room_wall(gap: tuple[float, float]) -> np.ndarray:
    """The U-shaped wall as one polygon ring, open at the bottom between ``gap``."""
    lo, hi = ROOM_OUTER
    ilo, ihi = ROOM_INNER
    g0, g1 = gap
    return np.array([[g0, lo], [lo, lo], [lo, hi], [hi, hi], [hi, lo], [g1, lo], [g1, ilo],
                     [ihi, ilo], [ihi, ihi], [ilo, ihi], [ilo, ilo], [g0, ilo]])


def room_points() -> np.ndarray:
    """28 points 5 units inside the left, top and right walls, every 10 units."""
    left = [(105.0, y) for y in range(105, 196, 10)]
    top = [(x, 195.0) for x in range(115, 196, 10)]
    right = [(195.0, y) for y in range(185, 104, -10)]
    return np.array(left + top + right)


def room_motion() -> Problem:
    arm = Arm()
    goal_q = np.array([0.3, 0.15, 1.0, 1.1])
    return Problem(name="room_motion", arm=arm,
                   world=World(ROOM_BOUNDS, (room_wall((130.0, 170.0)),)),
                   start=ROOM_START.copy(),
                   goal=Goal(position=arm.end_effector(goal_q), config=goal_q))


def room_inspection() -> Problem:
    return Problem(name="room_inspection", arm=Arm(),
                   world=World(ROOM_BOUNDS, (room_wall((120.0, 180.0)),)),
                   start=ROOM_START.copy(), inspection=Inspection(points=room_points()))


def box(x0: float, y0: float, w: float, h: float) -> np.ndarray:
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])


CLUTTER_START = np.array([0.25, 1.46, -0.22, 1.03])


def cluttered_motion() -> Problem:
    """Course arm at the corner among nine obstacles; goal given as a position only."""
    obstacles = (
        box(90, 55, 20, 20), box(150, 15, 15, 35), box(30, 110, 30, 15), box(100, 95, 25, 25),
        box(170, 70, 30, 20), box(150, 150, 20, 45),
        np.array([[200, 130], [240, 120], [225, 160]]),
        np.array([[60, 170], [95, 165], [85, 200], [55, 195]]),
        box(200, 200, 40, 15),
    )
    return Problem(name="cluttered_motion", arm=Arm(),
                   world=World((0.0, 0.0, 299.0, 299.0), tuple(np.asarray(o, float) for o in obstacles)),
                   start=CLUTTER_START.copy(),
                   goal=Goal(position=np.array([165.0, 140.0]), tolerance=2.0))


def snake_inspection() -> Problem:
    """A 6-link arm based mid-world inspecting the faces of four boxes and a triangle."""
    obstacles = (box(40, 40, 40, 40), box(220, 40, 40, 40), box(40, 220, 40, 40),
                 box(220, 220, 40, 40), np.array([[140.0, 220.0], [160.0, 220.0], [150.0, 250.0]]))
    pts = []
    for x0, y0 in ((40, 40), (220, 40), (40, 220), (220, 220)):
        cx, cy = x0 + 20, y0 + 20
        # the three points on the face that looks at the base, 5 units off the face
        fx = x0 + 45 if cx < 150 else x0 - 5
        fy = y0 + 45 if cy < 150 else y0 - 5
        pts += [(fx, y0 + 10), (fx, y0 + 30), (x0 + 10, fy), (x0 + 30, fy)]
    pts += [(150.0, 212.0), (135.0, 235.0), (165.0, 235.0)]
    arm = Arm(links=(40.0, 35.0, 30.0, 25.0, 20.0, 15.0), base=(150.0, 150.0), fov=math.pi / 3,
              range=40.0)
    return Problem(name="snake_inspection", arm=arm,
                   world=World((0.0, 0.0, 300.0, 300.0), obstacles),
                   start=np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
                   inspection=Inspection(points=np.array(pts)))


#: IRIS-like scene (Fu, Kuntz, Salzman, Alterovitz's planar benchmark, rebuilt the way it is built).
IRIS_SIZE = 2.0
IRIS_LINKS = (0.2, 0.1, 0.2, 0.3, 0.1)
IRIS_BASE = (1.0, 0.0)
IRIS_N_BOXES = 10
IRIS_MAX_SIDE = 0.3
IRIS_POINT_SPACING = 0.02
IRIS_SEED = 2024
IRIS_START = np.array([math.pi / 2, 0.0, 0.0, 0.0, 0.0])
#: Motion-check resolution for the 2 x 2 world (workspace units).
IRIS_RESOLUTION = 0.05
#: Target coverage of an iris-like scene: this share of the points some configuration sees
#: (fraction). Some points of such a scene cannot be seen at all (iris_like: the base's own point
#: and 6 behind the bar against the left wall), so a target of every point is never reached;
#: research benchmarks count coverage of the viewable points, and issue 12 asks for 99 % of them.
IRIS_VIEWABLE_SHARE = 0.99
#: Uniform samples (and the seed) of the viewable-point estimate that sets the target: enough to
#: find the points only a few configurations see (iris_like: 393 of 400; 4000 find 391).
IRIS_VIEWABLE_SAMPLES, IRIS_VIEWABLE_SEED = 200_000, 0


def iris_like(seed: int = IRIS_SEED, name: str = "iris_like") -> Problem:
    """5-link arm on the bottom edge of [0, 2]^2, ten random boxes, 400 boundary points; paths
    priced in cspace (radians), as in the research benchmark; the target coverage is 99 % of the
    viewable points (:func:`iris_target`).

    Boxes that would make the start configuration invalid are redrawn (seeded by ``seed``).
    """
    rng = np.random.default_rng(seed)
    arm = Arm(links=IRIS_LINKS, base=IRIS_BASE, fov=math.pi / 2, range=None,
              joint_limits=((0.0, math.pi), None, None, None, None), self_occlusion=True)
    bounds = (0.0, 0.0, IRIS_SIZE, IRIS_SIZE)
    boxes: list[np.ndarray] = []
    while len(boxes) < IRIS_N_BOXES:
        w, h = rng.uniform(0.0, IRIS_MAX_SIDE, size=2)
        x0 = rng.uniform(0.0, IRIS_SIZE - w)
        y0 = rng.uniform(0.0, IRIS_SIZE - h)
        candidate = box(x0, y0, w, h)
        trial = World(bounds, (*boxes, candidate))
        if ArmValidity(arm, trial).is_valid(IRIS_START):
            boxes.append(candidate)
    k = np.arange(100) * IRIS_POINT_SPACING
    side = IRIS_SIZE
    pts = np.concatenate([
        np.stack([k, np.zeros_like(k)], axis=1),             # bottom, left to right
        np.stack([np.full_like(k, side), k], axis=1),         # right, bottom to top
        np.stack([side - k, np.full_like(k, side)], axis=1),  # top, right to left
        np.stack([np.zeros_like(k), side - k], axis=1),       # left, top to bottom
    ])
    problem = Problem(name=name, arm=arm, world=World(bounds, tuple(boxes)),
                      start=IRIS_START.copy(), inspection=Inspection(points=pts),
                      motion_options=MotionOptions(resolution=IRIS_RESOLUTION), cost_metric=Metric.CSPACE)
    return dataclasses.replace(problem, inspection=Inspection(points=pts, coverage=iris_target(problem)))


def iris_target(problem: Problem) -> float:
    """The target coverage (fraction of all points): :data:`IRIS_VIEWABLE_SHARE` of the points
    the viewable-point estimate finds, rounded up to whole points."""
    options = ViewableOptions(samples=IRIS_VIEWABLE_SAMPLES)
    viewable = estimate_viewable(problem, options, np.random.default_rng(IRIS_VIEWABLE_SEED)).count
    return math.ceil(IRIS_VIEWABLE_SHARE * viewable - COUNT_SLACK) / problem.n_points


BUILDERS = (room_motion, room_inspection, cluttered_motion, snake_inspection, iris_like)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "problems")
    parser.add_argument("--iris-seeds", type=int, nargs="+", default=None,
                        help="write only iris-like scenes with these obstacle seeds")
    args = parser.parse_args()
    if args.iris_seeds is not None:
        builders = [functools.partial(iris_like, seed, f"iris_like_seed{seed}") for seed in args.iris_seeds]
    else:
        builders = list(BUILDERS)
    for build in builders:
        problem = build()
        if not problem.validity.is_valid(problem.start):
            raise SystemExit(f"{problem.name}: start is invalid: {problem.validity.first_problem(problem.start)}")
        write_json_atomic(args.out / f"{problem.name}.json", problem_to_dict(problem))
        print(f"wrote {args.out / (problem.name + '.json')}")


if __name__ == "__main__":
    main()
