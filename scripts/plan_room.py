"""Plan the bundled room problem and write the path file and a picture (a starting point).

Usage::

    python scripts/plan_room.py [--problem problems/room_motion.json] [--planner rrt-connect]
        [--seed 0] [--time-limit 10] [--out-dir out] [--gif]

Writes ``<out-dir>/<problem>_<planner>_path.json`` (check it with ``planner check``) and
``<out-dir>/<problem>_<planner>.png``; with ``--gif`` also an animation of the motion.
The same thing from the command line: ``planner plan PROBLEM -o PATH.json --plot PNG``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.app.registry import DEFAULT_MOTION_PLANNER, PlannerKind, run_planner
from planner.core.pathcheck import check_path
from planner.files.atomic import write_json_atomic
from planner.files.path_file import path_file_data
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", type=Path, default=REPO / "problems" / "room_motion.json")
    parser.add_argument("--planner", choices=[k.value for k in PlannerKind], default=DEFAULT_MOTION_PLANNER.value)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=10.0, help="planning budget, seconds")
    parser.add_argument("--out-dir", type=Path, default=Path("out"))
    parser.add_argument("--gif", action="store_true", help="also write an animation of the motion")
    args = parser.parse_args(argv)

    problem = load_problem(args.problem)
    result = run_planner(problem, args.planner, {"max_time_s": args.time_limit}, args.seed)
    stem = f"{problem.name}_{args.planner.replace(':', '-')}"
    out_json = args.out_dir / f"{stem}_path.json"
    write_json_atomic(out_json, path_file_data(result, args.seed))
    print(f"{args.planner}: {result.status.value} in {result.time_s:.3f} s, {result.iterations} iterations, "
          f"cost {result.cost:.1f} -> {out_json}")
    if len(result.path):
        report = check_path(problem, result.path)
        print(f"checker: {'valid' if report.valid else 'INVALID'}, goal "
              f"{'reached' if report.goal_reached else 'NOT reached'}, cost {report.cost:.1f}")

    from planner.app import viz

    png = args.out_dir / f"{stem}.png"
    viz.save_plan_png(problem, result, png)
    print(f"picture -> {png}")
    if args.gif and len(result.path):
        gif = args.out_dir / f"{stem}.gif"
        viz.save_animation(problem, result.path, gif)
        print(f"animation -> {gif}")
    return 0 if result.solved else 1


if __name__ == "__main__":
    sys.exit(main())
