"""``planner roadmap build PROBLEM -o ROADMAP.npz``: build a reusable lazy PRM roadmap and save it."""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from planner.app.cli.common import EXIT_OK, check_writable
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")


def run_build(args: argparse.Namespace) -> int:
    """``planner roadmap build``."""
    from planner.core.budget import Deadline
    from planner.core.metrics import Metric
    from planner.motion.roadmap import Roadmap, RoadmapOptions

    check_writable(args.output, "-o")
    problem = load_problem(args.problem)
    metric = Metric(args.metric) if args.metric else problem.cost_metric
    defaults = RoadmapOptions()
    try:
        options = RoadmapOptions(samples=args.samples if args.samples is not None else defaults.samples,
                                 neighbours=args.neighbours if args.neighbours is not None else defaults.neighbours,
                                 metric=metric)
    except ValueError as exc:
        raise InputError("<command line>", "--samples/--neighbours", str(exc)) from None
    if args.batches < 1:
        raise InputError("<command line>", "--batches", f"must be >= 1, got {args.batches}")
    t0 = time.perf_counter()
    deadline = Deadline.after(args.time_limit) if args.time_limit else Deadline()
    roadmap = Roadmap(problem, options, np.random.default_rng(args.seed))
    for _ in range(args.batches):
        roadmap.grow(deadline)
    if args.certify:
        roadmap.certify(deadline)
    roadmap.save(args.output)
    print(f"wrote {args.output}: {len(roadmap)} nodes, {len(roadmap.pairs)} edges "
          f"({roadmap.certified_edges} certified), metric {metric.value}, seed {args.seed}, "
          f"{time.perf_counter() - t0:.2f} s")
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("roadmap", help="build a reusable PRM roadmap of a problem's arm and world",
                       description="Reusable lazy PRM roadmaps (one per arm, world and metric).")
    verbs = p.add_subparsers(dest="roadmap_command", required=True, parser_class=type(p))
    b = verbs.add_parser("build", help="sample and connect a roadmap and save it as .npz",
                         description="Sample valid nodes (uniform, Gaussian, bridge-test), connect each to its "
                         "nearest neighbours under the planning metric and write the roadmap atomically, with "
                         "a hash of the arm, world, metric and motion checker (a stale file is refused when "
                         "loaded). Exit 0 when written, 2 on bad input.")
    b.add_argument("problem", help="problem file (native or course JSON): gives the arm and the world")
    b.add_argument("-o", "--output", required=True, metavar="ROADMAP.npz", help="write the roadmap here")
    b.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    b.add_argument("--samples", type=int, default=None, metavar="K",
                   help="valid uniform nodes per batch (default: the roadmap default)")
    b.add_argument("--batches", type=int, default=1, metavar="B", help="growth batches (default 1)")
    b.add_argument("--neighbours", type=int, default=None, metavar="k", help="nearest neighbours per node")
    b.add_argument("--metric", choices=["joints", "cspace", "ee"], default=None,
                   help="planning metric (default: the problem's cost metric)")
    b.add_argument("--certify", action="store_true",
                   help="certify every edge now (slower to build, faster queries)")
    b.add_argument("--time-limit", type=float, default=None, metavar="S", help="cap on the build, seconds")
    b.set_defaults(func=run_build)
