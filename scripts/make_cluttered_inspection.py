"""Generate ``problems/cluttered_inspection.json``: a cluttered inspection problem for the course arm.

The 300 x 300 world with the course arm (links 80, 70, 40, 40, base (0, 0), camera FOV pi/3,
range 60) and nine boxes in the arm's reach: two *pockets* (three walls each, forming a U open
away from the base, see :func:`scripts.make_cluttered.pocket`'s layout) and three free-standing
boxes between them. Inspection points lie a little off the boxes' faces and inside the pockets,
so a camera must reach around walls and through the gaps between boxes to see them.

Only points some valid configuration sees are kept (a dense seeded uniform sample plus Gaussian
samples around its viewing configurations), so that the target coverage 1.0 is reachable; the
tour (:func:`planner.inspection.tour.plan_viewpoint_tour`) then confirms it on a few seeds
(``--check``). Only points the tour with DirectOrConnect legs sees on at least two of four long
runs are kept, so the file depends on the tour's version too (recorded with the tour of
December 2026: 28 of the 34 points). Default cost metric (joints). The same seed and tour give
the same file.

Usage: ``python scripts/make_cluttered_inspection.py [--out problems/cluttered_inspection.json]
[--seed 0] [--check 3]``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "scripts"))

from make_cluttered import BOUNDS, box  # noqa: E402  (a script next to this one)

from planner.core.arm import Arm  # noqa: E402
from planner.core.pathcheck import check_path  # noqa: E402
from planner.core.problem import Inspection, Problem  # noqa: E402
from planner.core.world import World  # noqa: E402
from planner.files.atomic import write_json_atomic  # noqa: E402
from planner.files.problem_file import problem_to_dict  # noqa: E402
from planner.inspection.tour import LegMode, TourOptions, plan_viewpoint_tour  # noqa: E402
from planner.motion.space import JointSpace  # noqa: E402

log = logging.getLogger("make_cluttered_inspection")

NAME = "cluttered_inspection"
#: Pockets: centre (units) and the side left open (0 right, 1 top: away from the base).
POCKETS = (((165.0, 55.0), 1), ((60.0, 165.0), 0))
#: Pocket inner half-width and wall thickness (units): wide enough for the camera's view inside.
POCKET_HALF, POCKET_WALL = 14.0, 8.0
#: Free-standing boxes ``(x0, y0, width, height)`` (units), between the pockets.
BOXES = ((105.0, 100.0, 25.0, 25.0), (175.0, 125.0, 20.0, 35.0), (120.0, 185.0, 35.0, 18.0))
#: Offset of a face point from its face (units), and spacing of the points along a face (units).
FACE_OFFSET, FACE_SPACING = 4.0, 12.0
#: Points inside a pocket: offsets from its centre along the depth (toward the back wall) and across (units).
POCKET_POINTS = ((-8.0, 0.0), (0.0, -9.0), (0.0, 9.0))
#: The start: joint angles (radians), valid in this world.
START = (1.57, -1.57, 0.0, 0.0)
#: Dense uniform sample deciding which points are viewable; Gaussian samples around its viewing
#: configurations (per point, and their standard deviation in radians).
DENSE_SAMPLES, REFINE_PER_POINT, REFINE_STD = 400_000, 200, 0.15
#: Chunk of configurations per visibility call.
CHUNK = 20_000
#: A point is kept only if the tour (DirectOrConnect legs, :data:`CONFIRM_ROUNDS` rounds) sees it
#: on at least :data:`CONFIRM_MIN` of :data:`CONFIRM_SEEDS` seeds: viewable *and* reachable from
#: the start, and not so rare that the tour with RRT-Connect legs would hardly ever get there.
CONFIRM_SEEDS, CONFIRM_ROUNDS, CONFIRM_MIN = (0, 1, 2, 3), 40, 2


def pocket_walls(centre: tuple[float, float], opening: int) -> list[np.ndarray]:
    """Three walls around ``centre``, open on side ``opening`` (0 right, 1 top)."""
    cx, cy = centre
    a, t = POCKET_HALF, POCKET_WALL
    walls = {
        0: box(cx + a, cy - a - t, t, 2 * (a + t)),
        1: box(cx - a - t, cy + a, 2 * (a + t), t),
        2: box(cx - a - t, cy - a - t, t, 2 * (a + t)),
        3: box(cx - a - t, cy - a - t, 2 * (a + t), t),
    }
    return [w for side, w in walls.items() if side != opening]


def face_points(x0: float, y0: float, w: float, h: float) -> list[tuple[float, float]]:
    """Points :data:`FACE_OFFSET` off every face of a box, about :data:`FACE_SPACING` apart."""
    out = []
    for lo, length, fixed_lo, fixed_hi, horizontal in ((x0, w, y0, y0 + h, True), (y0, h, x0, x0 + w, False)):
        count = max(1, round(length / FACE_SPACING))
        along = lo + (np.arange(count) + 0.5) * length / count
        for s in along:
            for f in (fixed_lo - FACE_OFFSET, fixed_hi + FACE_OFFSET):
                out.append((float(s), f) if horizontal else (f, float(s)))
    return out


def pocket_points(centre: tuple[float, float], opening: int) -> list[tuple[float, float]]:
    """Points inside a pocket: near its back wall and its two side walls."""
    depth = np.array([1.0, 0.0]) if opening == 0 else np.array([0.0, 1.0])
    across = np.array([-depth[1], depth[0]])
    c = np.asarray(centre)
    return [tuple(map(float, c + d * depth + s * across)) for d, s in POCKET_POINTS]


def layout() -> tuple[list[np.ndarray], np.ndarray]:
    """The obstacles and every candidate inspection point."""
    obstacles = [w for centre, opening in POCKETS for w in pocket_walls(centre, opening)]
    obstacles += [box(*b) for b in BOXES]
    points = [p for centre, opening in POCKETS for p in pocket_points(centre, opening)]
    points += [p for b in BOXES for p in face_points(*b)]
    world = World(BOUNDS, tuple(obstacles))
    pts = np.array(points)
    inside = (pts[:, 0] > BOUNDS[0]) & (pts[:, 1] > BOUNDS[1]) & (pts[:, 0] < BOUNDS[2]) & (pts[:, 1] < BOUNDS[3])
    return obstacles, pts[inside & ~world.in_obstacle(pts)]


def viewable(problem: Problem, rng: np.random.Generator) -> np.ndarray:
    """Points ``(P,)`` a valid configuration of a dense seeded sample (refined around the
    viewing configurations) sees."""
    space = JointSpace(problem.arm)
    sampler = space.sampler(rng)
    vis, n = problem.visibility, problem.n_points
    seen = vis.seen(problem.start).reshape(-1).copy()
    witnesses: list[np.ndarray] = []
    for _ in range(DENSE_SAMPLES // CHUNK):
        qs = sampler.uniform(CHUNK)
        qs = qs[problem.validity.is_valid(qs)]
        s = vis.seen(qs)
        seen |= s.any(axis=0)
        hit = qs[s.any(axis=1)]
        witnesses.append(hit[: REFINE_PER_POINT])
    around = np.vstack(witnesses)
    for chunk in np.array_split(around, max(1, len(around) // 100)):
        qs = np.vstack([sampler.gaussian(q, REFINE_STD, REFINE_PER_POINT // 10) for q in chunk])
        qs = qs[problem.validity.is_valid(qs)]
        seen |= vis.seen(qs).any(axis=0)
    log.info("viewable: %d of %d points", int(seen.sum()), n)
    return seen


def confirmed(problem: Problem) -> np.ndarray:
    """Points ``(P,)`` long tours with DirectOrConnect legs see on :data:`CONFIRM_MIN` of
    :data:`CONFIRM_SEEDS` (re-checked with :func:`check_path`): reachable from the start."""
    seen = np.zeros(problem.n_points, dtype=int)
    opts = TourOptions(leg_mode=LegMode.DIRECT, max_iterations=CONFIRM_ROUNDS)
    for seed in CONFIRM_SEEDS:
        rep = check_path(problem, plan_viewpoint_tour(problem, opts, np.random.default_rng(seed)).path)
        if rep.valid:
            seen[rep.seen] += 1
    keep = seen >= CONFIRM_MIN
    log.info("confirmed by the tour: %d of %d points (seen by runs: %s)", int(keep.sum()), problem.n_points,
             seen.tolist())
    return keep


def make_problem(seed: int) -> Problem:
    """The problem: the layout, its viewable points the tour confirms, target coverage 1.0."""
    obstacles, points = layout()
    arm = Arm()
    world = World(BOUNDS, tuple(obstacles))
    start = np.array(START)

    def problem(pts: np.ndarray) -> Problem:
        return Problem(name=NAME, arm=arm, world=world, start=start, inspection=Inspection(pts, 1.0))

    if not problem(points).validity.is_valid(start[None])[0]:
        raise SystemExit(f"the start {START} is not valid in this world")
    points = points[viewable(problem(points), np.random.default_rng(seed))]
    return problem(points[confirmed(problem(points))])


def check(problem: Problem, seeds: int) -> None:
    """The tour with DirectOrConnect legs on ``seeds`` seeds: coverage, RRT-Connect searches, time."""
    for seed in range(seeds):
        res = plan_viewpoint_tour(problem, TourOptions(leg_mode=LegMode.DIRECT), np.random.default_rng(seed))
        rep = check_path(problem, res.path)
        log.info("seed %d: %s coverage %.3f (checked %.3f, valid %s) cost %.2f, %.2f s, first full %s s, "
                 "%s RRT-Connect legs", seed, res.status.value, res.coverage, rep.coverage, rep.valid, rep.cost,
                 res.time_s, res.extra.get("first_solution_s"), res.extra.get("rrt_connections"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=REPO / "problems" / f"{NAME}.json")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check", type=int, default=0, help="tour seeds to confirm full coverage with")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    problem = make_problem(args.seed)
    write_json_atomic(args.out, problem_to_dict(problem))
    log.info("wrote %s: %d boxes, %d points", args.out, len(problem.world.obstacles), problem.n_points)
    if args.check:
        check(problem, args.check)


if __name__ == "__main__":
    main()
