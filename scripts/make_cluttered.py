"""Generate cluttered motion problems for the course arm into ``problems/`` (deterministic from a seed).

Each map is the 300 x 300 world with the course arm (links 80, 70, 40, 40) based at (0, 0): a
*pocket* (three boxes forming a U around the goal position, open to the right or the top, i.e.
away from the base: the arm has to reach around a wall into it) plus random boxes in the arm's
reach, six to nine boxes in all. A *gated* pocket (``--gap W``) also has two stubs on its open
side that leave a gap ``W`` units wide in the middle: the last link has to pass through that gap
nearly square to it, so the goal is reached through a narrow passage of the joint space (five
pocket boxes, one to four random ones). The start is the valid configuration (of a seeded batch) whose
end effector is farthest from the goal, so the query crosses the map. A map is kept only if the
goal is reachable from it (a count-bounded ``rrt-connect`` run through the planning pipeline must
solve it and the checker must accept the path), otherwise it is redrawn from the same generator.
The same seed gives the same file.

Usage: ``python scripts/make_cluttered.py [--seeds 1 2 3 4] [--gap W] [--out problems]`` writes
``cluttered_pocket_<seed>.json`` per seed. Without ``--gap`` each default seed gets its bundled
map's gap (:data:`DEFAULT_GAPS`: open pockets 1 and 2, gated pocket 5), so the command without
arguments rewrites the three bundled maps exactly. (Seeds 3 and 4 gave maps whose goal is not
really cut off — ``rrt-connect`` needed a few dozen iterations — and are no longer bundled. Seed 5
was picked among the gated maps of seeds 5 to 12 by the check run's iteration count logged
below; seed 6's gated map was dropped because the baselines' damped-least-squares IK found no
valid goal state for 4 to 5 of 20 seeds there, which is not a planning difficulty.)
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np

from planner.app.pipeline import plan
from planner.core.arm import Arm
from planner.core.problem import Goal, Problem
from planner.core.world import World
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import problem_to_dict

log = logging.getLogger("make_cluttered")

REPO = Path(__file__).resolve().parent.parent
#: Course-compatible bounds of a 300 x 300 world.
BOUNDS = (0.0, 0.0, 299.0, 299.0)
#: Default seeds of the bundled maps.
DEFAULT_SEEDS = (1, 2, 5)
#: Gap (units) of each bundled map's pocket opening (``None``: the whole side is open). A 14-unit
#: gap is about the narrowest the damped-least-squares IK of the baselines' goal states
#: (:func:`planner.motion.goals.make_goal_region`) still mostly solves (a 10-unit gap: it found
#: no valid goal state for 1 to 4 of 10 seeds).
DEFAULT_GAPS: dict[int, float | None] = {1: None, 2: None, 5: 14.0}
#: Pocket: inner half-width (units), wall thickness (units); the goal sits at its centre.
POCKET_HALF, POCKET_WALL = 11.0, 8.0
#: Goal distance from the base (units): inside the arm's reach, away from the base corner.
GOAL_RADIUS = (130.0, 200.0)
#: Random boxes besides the pocket's three, and their side lengths (units); a gated pocket has
#: two boxes more and as many random ones fewer.
EXTRA_BOXES = (3, 6)
#: Pocket boxes of an open and of a gated pocket.
OPEN_WALLS, GATED_WALLS = 3, 5
BOX_SIDE = (15.0, 40.0)
#: Random boxes keep this far (units) from the base and from the pocket's centre.
BASE_CLEARANCE, POCKET_CLEARANCE = 70.0, 35.0
#: Random boxes' centres lie within this distance (units) of the base: in the arm's way.
REACH_BAND = 210.0
#: Goal tolerance (units).
GOAL_TOLERANCE = 2.0
#: Reachability check: rrt-connect iteration budget, seed, and attempts before giving up.
CHECK_ITERATIONS, CHECK_SEED, MAX_ATTEMPTS = 60_000, 0, 50
#: Start candidates drawn per attempt (the valid one whose end effector is farthest from the goal
#: is the start: the query crosses the map).
START_DRAWS = 20_000


def box(x0: float, y0: float, w: float, h: float) -> np.ndarray:
    """Axis-aligned box ring."""
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])


def pocket(centre: np.ndarray, opening: int, gap: float | None = None) -> list[np.ndarray]:
    """Three walls around ``centre``, open on side ``opening`` (0 right, 1 top, 2 left, 3 bottom;
    the maps use 0 and 1, the sides facing away from the base); with ``gap`` (units, less than
    the inner width) two stubs close the open side but for a gap that wide in its middle."""
    cx, cy = centre
    a, t = POCKET_HALF, POCKET_WALL
    walls = {
        0: box(cx + a, cy - a - t, t, 2 * (a + t)),   # right
        1: box(cx - a - t, cy + a, 2 * (a + t), t),   # top
        2: box(cx - a - t, cy - a - t, t, 2 * (a + t)),  # left
        3: box(cx - a - t, cy - a - t, 2 * (a + t), t),  # bottom
    }
    out = [w for side, w in walls.items() if side != opening]
    if gap is None:
        return out
    if not 0.0 < gap < 2 * a:
        raise ValueError(f"gap must be in (0, {2 * a:g}) units, got {gap:g}")
    stub = a - gap / 2  # from the inner corner to the gap
    if opening in (0, 2):  # a vertical side at x = cx + a (right) or cx - a - t (left)
        x0 = cx + a if opening == 0 else cx - a - t
        return [*out, box(x0, cy - a, t, stub), box(x0, cy + gap / 2, t, stub)]
    y0 = cy + a if opening == 1 else cy - a - t  # a horizontal side: top or bottom
    return [*out, box(cx - a, y0, stub, t), box(cx + gap / 2, y0, stub, t)]


def random_boxes(rng: np.random.Generator, centre: np.ndarray, count: int) -> list[np.ndarray]:
    """``count`` boxes inside the bounds and the arm's reach, clear of the base corner and of the pocket."""
    out: list[np.ndarray] = []
    while len(out) < count:
        w, h = rng.uniform(*BOX_SIDE, size=2)
        x0, y0 = rng.uniform(10.0, BOUNDS[2] - 10.0 - w), rng.uniform(10.0, BOUNDS[3] - 10.0 - h)
        mid = np.array([x0 + w / 2, y0 + h / 2])
        if not BASE_CLEARANCE + max(w, h) / 2 <= np.hypot(*mid) <= REACH_BAND:
            continue
        if np.abs(mid - centre).max() < POCKET_CLEARANCE + max(w, h) / 2:
            continue
        out.append(box(x0, y0, w, h))
    return out


def draw_map(rng: np.random.Generator, name: str, gap: float | None = None) -> Problem | None:
    """One candidate map (a gated pocket with ``gap``), or ``None`` when no valid start was drawn."""
    arm = Arm()
    r = rng.uniform(*GOAL_RADIUS)
    phi = rng.uniform(0.2, math.pi / 2 - 0.2)
    centre = np.array([r * math.cos(phi), r * math.sin(phi)])
    walls = pocket(centre, int(rng.integers(2)), gap)
    fewer = len(walls) - OPEN_WALLS  # six to nine boxes in all
    extra = int(rng.integers(EXTRA_BOXES[0] - fewer, EXTRA_BOXES[1] - fewer + 1))
    obstacles = walls + random_boxes(rng, centre, extra)
    world = World(BOUNDS, tuple(obstacles))
    probe = Problem(name=name, arm=arm, world=world, start=np.zeros(arm.n_joints))
    q = rng.uniform(-math.pi, math.pi, size=(START_DRAWS, arm.n_joints))
    ok = np.flatnonzero(probe.validity.is_valid(q))
    if not len(ok):
        return None
    far = ok[np.argmax(np.linalg.norm(arm.end_effector(q[ok]) - centre, axis=1))]
    return Problem(name=name, arm=arm, world=world, start=q[far],
                   goal=Goal(position=centre, tolerance=GOAL_TOLERANCE))


def make_map(seed: int, gap: float | None = None) -> Problem:
    """The map of ``seed`` (a gated pocket with ``gap``): the first candidate whose goal the
    checker confirms reachable."""
    rng = np.random.default_rng(seed)
    name = f"cluttered_pocket_{seed}"
    for attempt in range(MAX_ATTEMPTS):
        problem = draw_map(rng, name, gap)
        if problem is None:
            continue
        try:
            out = plan(problem, "rrt-connect", {"max_iterations": CHECK_ITERATIONS, "max_time_s": 120.0},
                       seed=CHECK_SEED, post=None)
        except ValueError as exc:  # e.g. no valid configuration reaches the goal position
            log.info("%s attempt %d: %s", name, attempt, exc)
            continue
        if out.success:
            log.info("%s: attempt %d, %d boxes, reachable (rrt-connect seed %d: %d iterations, %.2f s)", name,
                     attempt, len(problem.world.obstacles), CHECK_SEED, out.result.iterations, out.result.time_s)
            return problem
        log.info("%s attempt %d: %s", name, attempt, out.result.reason)
    raise SystemExit(f"{name}: no reachable map in {MAX_ATTEMPTS} attempts")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    parser.add_argument("--gap", type=float, default=None,
                        help="gap (units) of the pocket's opening; default: each bundled seed's own (DEFAULT_GAPS)")
    parser.add_argument("--out", type=Path, default=REPO / "problems")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for seed in args.seeds:
        problem = make_map(seed, args.gap if args.gap is not None else DEFAULT_GAPS.get(seed))
        path = args.out / f"{problem.name}.json"
        write_json_atomic(path, problem_to_dict(problem))
        log.info("wrote %s", path)


if __name__ == "__main__":
    main()
