"""Throughput of the validity and motion checks (medians over repeated runs).

For each problem, on uniformly random configurations (radians in [-pi, pi)):

* batch ``ArmValidity.is_valid`` and ``ArmValidity.check`` (validity + clearance);
* one at a time: ``is_valid_one`` on plain floats, and ``is_valid`` on batches of one (numpy,
  for contrast);
* the shapely reference (``planner.core.reference.is_valid``), the baseline of the speed-ups;
* ``MotionChecker.motions_valid`` on random short motions between valid configurations.

Usage: ``python scripts/bench_validity.py [--problem FILE ...] [--repeats 5] [--batch 20000]``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from benchlib import median_time

from planner.core import reference
from planner.core.problem import Problem
from planner.files.problem_file import load_problem

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
DEFAULT_PROBLEMS = (PROBLEMS / "room_motion.json", PROBLEMS / "cluttered_motion.json")


def short_motions(problem: Problem, count: int, max_step: float,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` motions between valid configurations, each joint moving up to ``max_step`` rad."""
    n = problem.arm.n_joints
    a_out, b_out = [], []
    have = 0
    while have < count:
        a = rng.uniform(-math.pi, math.pi, size=(20 * count, n))
        a = a[problem.validity.is_valid(a)]
        b = a + rng.uniform(-max_step, max_step, size=a.shape)
        keep = problem.validity.is_valid(b)
        a_out.append(a[keep])
        b_out.append(b[keep])
        have += int(keep.sum())
    return np.concatenate(a_out)[:count], np.concatenate(b_out)[:count]


def bench(problem: Problem, args: argparse.Namespace, rng: np.random.Generator) -> None:
    v = problem.validity
    n = problem.arm.n_joints
    q = rng.uniform(-math.pi, math.pi, size=(args.batch, n))
    q_one = q[: args.one].tolist()
    q_ref = q[: args.reference].tolist()
    q_b1 = q[: args.one, None, :]

    rates = {
        "is_valid (batch)": args.batch / median_time(lambda: v.is_valid(q), args.repeats),
        "check (batch, + clearance)": args.batch / median_time(lambda: v.check(q), args.repeats),
        "is_valid_one (plain floats)": len(q_one) / median_time(
            lambda: [v.is_valid_one(row) for row in q_one], args.repeats),
        "is_valid on batches of 1": len(q_b1) / median_time(
            lambda: [v.is_valid(row) for row in q_b1], args.repeats),
        "shapely reference": len(q_ref) / median_time(
            lambda: [reference.is_valid(problem.arm, problem.world, row) for row in q_ref],
            args.repeats),
    }
    base = rates["shapely reference"]
    print(f"\n{problem.name}: {n} links, {problem.world.n_edges} obstacle edges, "
          f"{v.is_valid(q).mean():.0%} of random configurations valid")
    for label, rate in rates.items():
        print(f"  {label:<30} {rate:>12,.0f} configs/s   {rate / base:>7.1f} x reference")

    a, b = short_motions(problem, args.motions, args.max_step, rng)
    mc = problem.motion
    mc.states_checked = 0
    t = median_time(lambda: mc.motions_valid(a, b), args.repeats)
    states = mc.states_checked / (args.repeats + 1) / len(a)
    accepted = mc.motions_valid(a, b).mean()
    print(f"  {'motions_valid (batch)':<30} {len(a) / t:>12,.0f} motions/s   "
          f"({states:.1f} states per motion, resolution {mc.options.resolution:g}, "
          f"{accepted:.0%} accepted, joints moving up to {args.max_step:g} rad)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", type=Path, nargs="+", default=list(DEFAULT_PROBLEMS),
                        help="problem files (default: room_motion and cluttered_motion)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per figure (median)")
    parser.add_argument("--batch", type=int, default=20000, help="configurations per batch call")
    parser.add_argument("--one", type=int, default=5000,
                        help="configurations checked one at a time")
    parser.add_argument("--reference", type=int, default=500,
                        help="configurations checked with the shapely reference")
    parser.add_argument("--motions", type=int, default=2000, help="motions per motions_valid call")
    parser.add_argument("--max-step", type=float, default=0.2,
                        help="largest joint move of a random motion (radians)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    args = parser.parse_args()
    for name in ("repeats", "batch", "one", "reference", "motions"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    if args.one > args.batch or args.reference > args.batch:
        parser.error("--one and --reference cannot exceed --batch")
    rng = np.random.default_rng(args.seed)
    print(f"median of {args.repeats} runs; batch {args.batch}, one-at-a-time {args.one}, "
          f"reference {args.reference}, motions {args.motions}")
    for path in args.problem:
        bench(load_problem(path), args, rng)


if __name__ == "__main__":
    main()
