"""Generate cluttered motion problems for the course arm into ``problems/`` (deterministic from a seed).

Each map is the 300 x 300 world with the course arm (links 80, 70, 40, 40) based at (0, 0): a
*pocket* (three boxes forming a U around the goal position, open to the right or the top, i.e.
away from the base: the arm has to reach around a wall into it) plus random boxes in the arm's
reach, six to nine boxes in all. The start is the valid configuration (of a seeded batch) whose
end effector is farthest from the goal, so the query crosses the map. A map is kept only if the
goal is reachable from it (a count-bounded ``rrt-connect`` run through the planning pipeline must
solve it and the checker must accept the path), otherwise it is redrawn from the same generator.
The same seed gives the same file.

Usage: ``python scripts/make_cluttered.py [--seeds 1 2 3 4] [--out problems]`` writes
``cluttered_pocket_<seed>.json`` per seed.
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
DEFAULT_SEEDS = (1, 2, 3, 4)
#: Pocket: inner half-width (units), wall thickness (units); the goal sits at its centre.
POCKET_HALF, POCKET_WALL = 11.0, 8.0
#: Goal distance from the base (units): inside the arm's reach, away from the base corner.
GOAL_RADIUS = (130.0, 200.0)
#: Random boxes besides the pocket's three, and their side lengths (units).
EXTRA_BOXES = (3, 6)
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


def pocket(centre: np.ndarray, opening: int) -> list[np.ndarray]:
    """Three walls around ``centre``, open on side ``opening`` (0 right, 1 top, 2 left, 3 bottom;
    the maps use 0 and 1, the sides facing away from the base)."""
    cx, cy = centre
    a, t = POCKET_HALF, POCKET_WALL
    walls = {
        0: box(cx + a, cy - a - t, t, 2 * (a + t)),   # right
        1: box(cx - a - t, cy + a, 2 * (a + t), t),   # top
        2: box(cx - a - t, cy - a - t, t, 2 * (a + t)),  # left
        3: box(cx - a - t, cy - a - t, 2 * (a + t), t),  # bottom
    }
    return [w for side, w in walls.items() if side != opening]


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


def draw_map(rng: np.random.Generator, name: str) -> Problem | None:
    """One candidate map, or ``None`` when no valid start was drawn."""
    arm = Arm()
    r = rng.uniform(*GOAL_RADIUS)
    phi = rng.uniform(0.2, math.pi / 2 - 0.2)
    centre = np.array([r * math.cos(phi), r * math.sin(phi)])
    obstacles = pocket(centre, int(rng.integers(2))) + random_boxes(rng, centre, int(rng.integers(EXTRA_BOXES[0],
                                                                                                   EXTRA_BOXES[1] + 1)))
    world = World(BOUNDS, tuple(obstacles))
    probe = Problem(name=name, arm=arm, world=world, start=np.zeros(arm.n_joints))
    q = rng.uniform(-math.pi, math.pi, size=(START_DRAWS, arm.n_joints))
    ok = np.flatnonzero(probe.validity.is_valid(q))
    if not len(ok):
        return None
    far = ok[np.argmax(np.linalg.norm(arm.end_effector(q[ok]) - centre, axis=1))]
    return Problem(name=name, arm=arm, world=world, start=q[far],
                   goal=Goal(position=centre, tolerance=GOAL_TOLERANCE))


def make_map(seed: int) -> Problem:
    """The map of ``seed``: the first candidate whose goal the checker confirms reachable."""
    rng = np.random.default_rng(seed)
    name = f"cluttered_pocket_{seed}"
    for attempt in range(MAX_ATTEMPTS):
        problem = draw_map(rng, name)
        if problem is None:
            continue
        try:
            out = plan(problem, "rrt-connect", {"max_iterations": CHECK_ITERATIONS, "max_time_s": 120.0},
                       seed=CHECK_SEED, post=None)
        except ValueError as exc:  # e.g. no valid configuration reaches the goal position
            log.info("%s attempt %d: %s", name, attempt, exc)
            continue
        if out.success:
            log.info("%s: attempt %d, %d boxes, reachable", name, attempt, len(problem.world.obstacles))
            return problem
        log.info("%s attempt %d: %s", name, attempt, out.result.reason)
    raise SystemExit(f"{name}: no reachable map in {MAX_ATTEMPTS} attempts")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    parser.add_argument("--out", type=Path, default=REPO / "problems")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for seed in args.seeds:
        problem = make_map(seed)
        path = args.out / f"{problem.name}.json"
        write_json_atomic(path, problem_to_dict(problem))
        log.info("wrote %s", path)


if __name__ == "__main__":
    main()
