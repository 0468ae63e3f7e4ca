"""``planner info PROBLEM``: describe a problem."""

from __future__ import annotations

import argparse
import logging
import math

import numpy as np

from planner.app.cli.common import EXIT_OK, fmt_point, short_list
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")


def run(args: argparse.Namespace) -> int:
    """``planner info PROBLEM``."""
    problem = load_problem(args.problem)
    arm, world = problem.arm, problem.world
    xmin, ymin, xmax, ymax = world.bounds
    lines = [
        f"problem   {problem.name} ({problem.format} format, {problem.source})",
        f"world     bounds [{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}], "
        f"{len(world.obstacles)} obstacle(s), {world.n_edges} edges",
        f"robot     {arm.n_joints} links {list(arm.links)}, base {arm.base}, base angle {arm.base_angle:g} rad, "
        f"reach {arm.reach:g}",
        f"camera    fov {math.degrees(arm.fov):.1f} deg, range "
        f"{'unlimited' if arm.range is None else f'{arm.range:g}'}"
        f"{', self-occlusion' if arm.self_occlusion else ''}",
    ]
    if arm.joint_limits is not None:
        lines.append("limits    " + ", ".join(
            "free" if lim is None else f"[{lim[0]:.3f}, {lim[1]:.3f}]" for lim in arm.joint_limits))
    ee = arm.end_effector(problem.start)
    lines.append(f"start     {problem.start.tolist()} valid, end effector {fmt_point(ee)}")
    if problem.goal is not None:
        g = problem.goal
        if g.config is not None:
            status = "valid" if problem.validity.is_valid(g.config) else "INVALID"
            lines.append(f"goal      config {g.config.tolist()} {status}, end effector "
                         f"{fmt_point(g.position)}, tolerance {g.tolerance:g}")
        else:
            dist = float(np.hypot(*(g.position - np.asarray(arm.base))))
            reach = "within reach" if dist <= arm.reach + g.tolerance else "OUT OF REACH"
            lines.append(f"goal      position {fmt_point(g.position)} ({reach}), tolerance {g.tolerance:g}")
    else:
        lines.append("goal      none")
    if problem.inspection is not None:
        seen = np.nonzero(problem.visibility.seen(problem.start))[0]
        from planner.inspection.coverage import points_needed
        from planner.inspection.viewable import INFO_SEED, estimate_viewable

        fraction, needed = points_needed(problem, None)
        lines.append(f"inspect   {problem.n_points} points, target coverage {fraction:g} ({needed} points); "
                     f"the start sees {len(seen)}{' ' + short_list(seen.tolist()) if len(seen) else ''}")

        est = estimate_viewable(problem, rng=np.random.default_rng(INFO_SEED))
        certain = f" ({len(est.reasons)} for certain)" if est.reasons else ""
        lines.append(f"viewable  ≈ {est.count} of {problem.n_points} (sampling + IK); "
                     f"unseeable: {short_list(est.unseeable)}{certain}")
    else:
        lines.append("inspect   none")
    print("\n".join(lines))
    return EXIT_OK




def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="describe a problem file")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.set_defaults(func=run)
