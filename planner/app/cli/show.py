"""``planner show PROBLEM [PATH ...]``: pictures of a problem and any paths, made by any code."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from planner.app.cli.common import EXIT_OK, check_writable, same_file
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")
#: What bad flags are reported against.
WHERE = "command line"


def _check_outputs(args: argparse.Namespace) -> None:
    """At least one picture; writable targets that overwrite none of the inputs."""
    if args.plot is None and args.gif is None:
        raise InputError(WHERE, "--plot", "nothing to draw into: give --plot PNG and/or --gif GIF")
    for flag, out in (("--plot", args.plot), ("--gif", args.gif)):
        if out is None:
            continue
        check_writable(out, flag)
        for given in (args.problem, *args.paths):
            if same_file(out, given):
                raise InputError(out, flag, f"refusing to overwrite the input {given}")
    if args.gif is not None and not args.paths:
        raise InputError(WHERE, "--gif", "an animation needs a PATH")
    if args.gif is not None and Path(args.gif).suffix.lower() not in (".gif", ".mp4"):
        raise InputError(args.gif, "--gif", "use a .gif (or .mp4) file name")


def _label(name: str, report: object, problem: object) -> str:
    """Legend text of one path: file name, validity, cost and coverage from the checker."""
    parts = [name, "valid" if report.valid else "INVALID"]
    parts.append(f"cost {report.cost:.4g} ({problem.cost_metric.value})")
    if report.coverage is not None:
        parts.append(f"coverage {report.coverage:.0%}")
    if report.goal_reached is not None:
        parts.append("goal reached" if report.goal_reached else "goal NOT reached")
    return ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Read the problem and the paths, re-check each path, draw the picture and/or the animation."""
    from planner.app import viz
    from planner.core.pathcheck import check_path
    from planner.files.path_file import read_path

    _check_outputs(args)
    problem = load_problem(args.problem)
    paths = []
    for file in args.paths:
        path = read_path(file, problem.arm.n_joints)
        report = check_path(problem, path)
        if not report.valid:
            log.warning("%s: %s", file, report.problems[0])
        paths.append((_label(Path(file).name, report, problem), path))
        print(f"{file}: {_label(Path(file).name, report, problem)[len(Path(file).name) + 2:]}")
    if args.plot is not None:
        viz.save_figure(viz.show_figure(problem, paths), args.plot)
        print(f"-> {args.plot}")
    if args.gif is not None:
        if len(paths) > 1:
            log.warning("--gif animates the first path only (%s)", args.paths[0])
        frames = viz.save_animation(problem, paths[0][1], args.gif)
        print(f"-> {args.gif} ({frames} frames)")
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "show", help="draw a problem and any path files (ours, course text, .npy)",
        description="Draw the problem (world, obstacles, start, goal, inspection points) and the\n"
        "given paths, each re-checked and labelled with its validity, cost and coverage; inspection\n"
        "points are coloured by whether some path sees them (from a waypoint, or only while moving).\n"
        "Paths may come from any code: our JSON path files, bare JSON lists, .npy arrays or course\n"
        "text (one configuration per line).", formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("problem", metavar="PROBLEM", help="problem file (native or course JSON)")
    p.add_argument("paths", nargs="*", metavar="PATH", help="path files to draw (any number)")
    p.add_argument("--plot", metavar="PNG", help="write the picture here")
    p.add_argument("--gif", metavar="GIF", help="write an animation of the first path (.gif, or .mp4 with ffmpeg)")
    p.set_defaults(func=run)
