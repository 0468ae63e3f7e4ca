"""Run the issues' standard experiment grids with ``planner bench``.

Usage::

    python scripts/grids.py motion     [--seeds 100] [--workers W | --scheduler A] [--out results/motion]
    python scripts/grids.py inspection [--seeds 50]  [--workers W | --scheduler A] [--out results/inspection]

``motion`` (issue 3): the bundled room problem and the course ``map_mp.json`` with the default
planner (rrt-connect) and the seed's RRT, extension E1/E2 x goal bias 0.05/0.2, 10 s each; the
summary's time ratios are to the seed's RRT (E2, goal bias 0.05).
``inspection`` (issue 5): the bundled room inspection problem and the course ``map_ip.json``
with every inspection planner of the registry at coverage 0.5/0.75/1.0, 30 s each.
Course maps are looked up in ``--course-maps`` and skipped with a note when absent.
``--scheduler`` (``local:N`` or ``tcp://host:8786``) runs the grid on Dask. Any other
``planner bench`` argument can follow ``--`` (e.g. ``-- --max-iterations 5000``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.app.cli import main as planner_main
from planner.app.registry import PlannerKind

REPO = Path(__file__).resolve().parents[1]
#: Where the course map files usually live (next to the repository, never inside it).
DEFAULT_COURSE_MAPS = REPO.parent / "shared" / "course-maps"

GRIDS = {
    "motion": {
        "problems": [REPO / "problems" / "room_motion.json"],
        "course": ["map_mp.json"],
        "args": ["--planner", "rrt-connect", "--planner", "rrt", "--extend", "e1", "e2",
                 "--goal-bias", "0.05", "0.2", "--time-limit", "10",
                 "--baseline", "rrt,extend=e2,goal_bias=0.05"],
        "seeds": 100,
    },
    "inspection": {
        "problems": [REPO / "problems" / "room_inspection.json"],
        "course": ["map_ip.json"],
        "args": ["--coverage", "0.5", "0.75", "1.0", "--time-limit", "30"],
        "seeds": 50,
    },
}


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, assemble the ``planner bench`` command line and run it."""
    argv = sys.argv[1:] if argv is None else argv
    extra: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("grid", choices=sorted(GRIDS), help="which experiment to run")
    parser.add_argument("--seeds", type=int, help="seeds per setting (default: the issue's)")
    parser.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    parser.add_argument("--scheduler", help="run on Dask: local:N or a scheduler address")
    parser.add_argument("--out", help="output folder (default out/<grid>, ignored by git)")
    parser.add_argument("--course-maps", type=Path, default=DEFAULT_COURSE_MAPS,
                        help=f"folder with the course map files (default {DEFAULT_COURSE_MAPS})")
    args = parser.parse_args(argv)
    grid = GRIDS[args.grid]
    problems = [str(p) for p in grid["problems"]]
    for name in grid["course"]:
        path = args.course_maps / name
        if path.is_file():
            problems.append(str(path))
        else:
            print(f"note: {path} not found; running without it", file=sys.stderr)
    bench = ["bench", *problems, *grid["args"], "--seeds", str(args.seeds or grid["seeds"]),
             "--out", args.out or str(REPO / "out" / args.grid)]
    if args.grid == "inspection":
        for kind in PlannerKind:
            if kind.is_inspection:
                bench += ["--planner", kind.value]
    if args.workers is not None:
        bench += ["--workers", str(args.workers)]
    if args.scheduler is not None:
        bench += ["--scheduler", args.scheduler]
    return planner_main(bench + extra)


if __name__ == "__main__":
    sys.exit(main())
