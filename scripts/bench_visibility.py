"""Throughput of the batch visibility test (medians over repeated runs).

For each problem, on valid uniformly random configurations, times
:meth:`planner.core.visibility.Visibility.seen` against a baseline measured in the same run: the
plain formulation that tests every candidate sight segment against every obstacle edge with
:meth:`planner.core.world.World.segments_blocked` (what ``Visibility`` did before its precomputed
edge screen). Both answers are compared element by element; the script fails if they differ.
Rates are (configurations x points) per second, for several batch sizes (planners call the
test with a handful of configurations at a time, samplers with thousands).

Usage: ``python scripts/bench_visibility.py [--problem FILE ...] [--batch 1 16 1000] [--repeats 7]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from benchlib import median_time

from planner.core.arm import wrap_angle
from planner.core.geometry import segments_intersect
from planner.core.problem import Problem
from planner.core.visibility import Visibility
from planner.files.problem_file import load_problem
from planner.motion.space import JointSpace

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
DEFAULT_PROBLEMS = (PROBLEMS / "room_inspection.json", PROBLEMS / "iris_like.json")
DEFAULT_BATCHES = (1, 16, 1000)


def baseline_seen(vis: Visibility, q: np.ndarray) -> np.ndarray:
    """``seen`` without the edge screen: every candidate sight segment against every edge."""
    arm, world = vis.arm, vis.world
    joints, heading = arm.joint_positions(q), arm.heading(q)
    ee = joints[:, -1, :]
    d = vis.points[None, :, :] - ee[:, None, :]
    dist2 = (d * d).sum(axis=-1)
    r = arm.sensor_range
    cand = dist2 <= r * r
    off = np.abs(wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - heading[:, None]))
    cand &= (off <= 0.5 * arm.fov) | (dist2 == 0.0)
    cand &= ~world.in_obstacle(vis.points)[None, :]
    bi, pi = np.nonzero(cand)
    if len(bi) and world.n_edges:
        blocked = world.segments_blocked(ee[bi], vis.points[pi])
        cand[bi[blocked], pi[blocked]] = False
        bi, pi = bi[~blocked], pi[~blocked]
    if len(bi) and vis.self_occlusion and joints.shape[1] > 2:
        a, b = joints[bi, :-2, :], joints[bi, 1:-1, :]
        hit = segments_intersect(ee[bi, None, :], vis.points[pi, None, :], a, b).any(axis=1)
        cand[bi[hit], pi[hit]] = False
    return cand


def valid_configs(problem: Problem, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` valid configurations drawn uniformly (limited joints within their limits)."""
    sampler = JointSpace(problem.arm).sampler(rng)
    found, have = [], 0
    while have < count:
        q = sampler.uniform(4 * count)
        q = q[problem.validity.is_valid(q)]
        found.append(q)
        have += len(q)
    return np.concatenate(found)[:count]


def bench(problem: Problem, args: argparse.Namespace, rng: np.random.Generator) -> bool:
    """Print one table for ``problem``; return whether both implementations agreed."""
    vis = problem.visibility
    n_pts = vis.n_points
    q = valid_configs(problem, max(args.batch), rng)
    build = median_time(lambda: Visibility(problem.arm, problem.world, vis.points), args.repeats)
    fast, slow = vis.seen(q), baseline_seen(vis, q)
    agree = bool(np.array_equal(fast, slow))
    print(f"\n{problem.name}: {n_pts} points, {problem.world.n_edges} edges, {problem.arm.n_joints} links, "
          f"self-occlusion {'on' if vis.self_occlusion else 'off'}; {fast.mean():.3f} of pairs seen; "
          f"answers {'identical' if agree else 'DIFFER'}; construction {1e3 * build:.2f} ms")
    print(f"{'batch':>6} {'unscreened pairs/s':>19} {'Visibility pairs/s':>19} {'speed-up':>9}")
    for size in args.batch:
        # as many batches as fit in the configurations drawn, so small batches are timed over
        # many calls (a planner's pattern) and large ones over one
        chunks = [q[s : s + size] for s in range(0, len(q) - size + 1, size)]
        pairs = sum(len(c) for c in chunks) * n_pts
        t_slow = median_time(lambda chunks=chunks: [baseline_seen(vis, c) for c in chunks], args.repeats)
        t_fast = median_time(lambda chunks=chunks: [vis.seen(c) for c in chunks], args.repeats)
        print(f"{size:>6} {pairs / t_slow:>19.3g} {pairs / t_fast:>19.3g} {t_slow / t_fast:>8.1f}x")
    return agree


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", action="append", type=Path, help="problem file (repeatable); "
                    "default: room_inspection and iris_like")
    ap.add_argument("--batch", type=int, nargs="+", default=list(DEFAULT_BATCHES),
                    help=f"configurations per call (default {' '.join(map(str, DEFAULT_BATCHES))})")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats per measurement (median)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the configurations")
    args = ap.parse_args(argv)
    if min(args.batch) < 1 or args.repeats < 1:
        ap.error("--batch sizes and --repeats must be >= 1")
    rng = np.random.default_rng(args.seed)
    ok = True
    for path in args.problem or DEFAULT_PROBLEMS:
        ok &= bench(load_problem(path), args, rng)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
