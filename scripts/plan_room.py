"""Plan the bundled room problem and write the path file and a picture (a starting point).

Usage::

    python scripts/plan_room.py [--problem problems/room_motion.json] [--planner rrt-connect]
        [--seed 0] [--time-limit 10] [--post {shortcut,nlp,all}] [--out-dir out] [--gif]

Plans, post-processes (only with ``--post``) and re-checks with one
:func:`planner.app.pipeline.plan` call, then writes ``<out-dir>/<problem>_<planner>_path.json``
(check it with ``planner check``) and ``<out-dir>/<problem>_<planner>.png``; with ``--gif`` also
an animation of the motion. Exits 0 when the checker accepts the path, 1 otherwise.
The same thing from the command line: ``planner plan PROBLEM --no-smooth -o PATH.json --plot PNG``
(``--post M`` is ``planner plan``'s ``--smooth-method M``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.app.pipeline import plan
from planner.app.registry import DEFAULT_MOTION_PLANNER, PlannerKind
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", type=Path, default=REPO / "problems" / "room_motion.json")
    parser.add_argument("--planner", choices=[k.value for k in PlannerKind], default=DEFAULT_MOTION_PLANNER.value)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=10.0, help="planning budget, seconds")
    parser.add_argument("--post", choices=["shortcut", "nlp", "all"], default=None,
                        help="post-process the path as `planner plan` does (default: keep the planner's path)")
    parser.add_argument("--out-dir", type=Path, default=Path("out"))
    parser.add_argument("--gif", action="store_true", help="also write an animation of the motion")
    args = parser.parse_args(argv)

    problem = load_problem(args.problem)
    out = plan(problem, args.planner, {"max_time_s": args.time_limit}, args.seed, post=args.post)
    result, report = out.result, out.check
    stem = f"{problem.name}_{args.planner.replace(':', '-')}"
    out_json = args.out_dir / f"{stem}_path.json"
    write_json_atomic(out_json, out.path_file())
    smoothed = ("" if out.smoothing is None
                else f" (raw {out.raw_cost:.1f}, {args.post} in {out.smoothing.time_s:.2f} s)")
    print(f"{args.planner}: {result.status.value} in {result.time_s:.3f} s, {result.iterations} iterations, "
          f"cost {result.cost:.1f}{smoothed} -> {out_json}")
    if report is not None:
        reached = ("" if report.goal_reached is None
                   else f", goal {'reached' if report.goal_reached else 'NOT reached'}")
        covered = "" if report.coverage is None else f", coverage {report.coverage:.0%} (target {out.target:.0%})"
        print(f"checker: {'valid' if report.valid else 'INVALID'}{reached}{covered}, cost {report.cost:.1f}, "
              f"{'success' if out.success else 'NO success'}")

    from planner.app import viz

    png = args.out_dir / f"{stem}.png"
    viz.save_plan_png(problem, result, png)
    print(f"picture -> {png}")
    if args.gif and len(result.path):
        gif = args.out_dir / f"{stem}.gif"
        viz.save_animation(problem, result.path, gif)
        print(f"animation -> {gif}")
    return 0 if out.success else 1


if __name__ == "__main__":
    sys.exit(main())
