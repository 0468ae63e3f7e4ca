"""Time the picture writers: the plan PNG and the GIF animation.

Usage: ``python scripts/bench_viz.py [--problem problems/room_inspection.json] [--repeats 3]
[--frames 60] [--seed 0]``

The path comes from the default planner through :func:`planner.app.pipeline.plan` without
post-processing (or, for a problem without a goal, a fixed sweep through the start and a few
configurations). The GIF writer (cached background + blitting, one shared palette) is compared
with the baseline of matplotlib's own ``PillowWriter`` redrawing the whole figure every frame,
on the same frames in the same run. Prints medians over the repeats (each after one warm-up
run), frames per second, file sizes and the speed-up ratio.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from benchlib import median_time

from planner.app import viz
from planner.app.pipeline import plan
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]
#: Waypoints used when the problem has no goal to plan for (visibility does not need validity).
SWEEP = np.array([[0.78, -0.78, 0.0, 0.0], [1.2, -0.5, 0.3, 0.2], [1.0, 0.2, 0.6, 0.8],
                  [0.3, 0.15, 1.0, 1.1], [0.2, 0.4, 1.0, 1.5]])


def result_to_draw(problem: Problem, seed: int) -> PlanResult:
    """A result to draw: a planned path, or the fixed sweep for problems without a goal."""
    if problem.goal is not None:
        out = plan(problem, options={"max_time_s": 30.0}, seed=seed, post=None)
        if not out.success:
            print(f"note: the checker does not accept the planned path ({out.result.reason})", file=sys.stderr)
        return out.result
    path = SWEEP if problem.arm.n_joints == SWEEP.shape[1] else np.array([problem.start])
    return PlanResult(path=path, status=Status.SOLVED, cost=float("nan"), iterations=0,
                      time_s=0.0, tree_size=0, reason="fixed sweep", planner="sweep")


def baseline_gif(problem: Problem, path: np.ndarray, out: Path, frames: int) -> None:
    """matplotlib's PillowWriter on the same figure: full redraw and own palette per frame."""
    from matplotlib import animation

    spacing = viz.GIF_SPACING * viz.world_diagonal(problem)
    anim = viz._Animation(problem, path, viz.motion_frames(problem, path, spacing, frames), viz.GIF_DPI)
    writer = animation.PillowWriter(fps=viz.GIF_FPS)
    with writer.saving(anim.fig, str(out), viz.GIF_DPI):
        for k in range(len(anim.frames)):
            anim.update(k)
            writer.grab_frame()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default=str(REPO / "problems" / "room_inspection.json"))
    parser.add_argument("--repeats", type=int, default=3, help="runs per measurement (median)")
    parser.add_argument("--frames", type=int, default=60, help="animation frames")
    parser.add_argument("--seed", type=int, default=0, help="planner seed")
    args = parser.parse_args()
    problem = load_problem(args.problem)
    result = result_to_draw(problem, args.seed)
    path = np.asarray(result.path)
    with tempfile.TemporaryDirectory() as tmp:
        png, gif, base = Path(tmp, "plan.png"), Path(tmp, "ours.gif"), Path(tmp, "base.gif")
        t_png = median_time(lambda: viz.save_plan_png(problem, result, png), args.repeats)
        t_gif = median_time(lambda: viz.save_animation(problem, path, gif, max_frames=args.frames),
                            args.repeats)
        t_base = median_time(lambda: baseline_gif(problem, path, base, args.frames), args.repeats)
        n = len(viz.motion_frames(problem, path, viz.GIF_SPACING * viz.world_diagonal(problem),
                                    args.frames))
        print(f"problem {problem.name}, {len(path)} waypoints, {n} frames, median of {args.repeats}")
        print(f"plan PNG           {t_png:7.3f} s  {png.stat().st_size / 1024:7.1f} KiB")
        print(f"GIF (ours)         {t_gif:7.3f} s  {gif.stat().st_size / 1024:7.1f} KiB  "
              f"{n / t_gif:6.1f} frames/s")
        print(f"GIF (PillowWriter) {t_base:7.3f} s  {base.stat().st_size / 1024:7.1f} KiB  "
              f"{n / t_base:6.1f} frames/s")
        print(f"speed-up           {t_base / t_gif:7.2f} x")


if __name__ == "__main__":
    main()
