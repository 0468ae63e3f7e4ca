"""Recorded planner outputs that a refactoring must reproduce.

Every planner runs on every bundled problem it applies to, seeds 0-2, bounded by iteration
counts (the time caps are far away), and the path file it would write is kept under
``tests/golden/`` without its wall-clock fields. ``PLANNER_RECORD_GOLDEN=1 pytest
tests/test_golden.py`` records them anew; only do that for a change that means to alter results.

A run must reproduce its recording exactly (:func:`first_difference`): the same keys, lengths,
strings, integers and flags, and every float to :data:`FLOAT_RTOL`. That tolerance is the
round-off of one platform against another (numpy's SIMD kernels differ from one CPU to the next in
the last bits: on an AVX-512 machine the snake's tour waypoints came out 2e-15 rad from their
recording), while a change of behaviour moves a path by far more, or changes its length.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.files.path_file import without_timing

GOLDEN = Path(__file__).resolve().parent / "golden"
PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
SEEDS = (0, 1, 2)
#: Far beyond what the iteration budgets need, so that only the counts decide a run.
TIME_CAP_S = 600.0

MOTION_PROBLEMS = ("room_motion", "cluttered_motion")
INSPECTION_PROBLEMS = ("room_inspection", "snake_inspection", "iris_like")
#: Planner -> iteration budget per problem kind.
MOTION_PLANNERS = {"rrt-connect": 20_000, "rrt": 20_000}
OMPL_PLANNERS = ("ompl:RRTConnect", "ompl:RRT", "ompl:KPIECE1")
INSPECTION_BUDGETS = {
    ("rrt-inspect", "room_inspection"): 3000,
    ("rrt-inspect", "snake_inspection"): 1500,
    ("rrt-inspect", "iris_like"): 200,
    ("viewpoint-tour", "room_inspection"): 3,
    ("viewpoint-tour", "snake_inspection"): 2,
    ("viewpoint-tour", "iris_like"): 1,
}
#: Planner options besides the budgets: the tour's inner stages get time caps as far away.
EXTRA_OPTIONS = {"viewpoint-tour": {"connect_time_s": TIME_CAP_S, "smooth_time_s": TIME_CAP_S}}
#: Relative (and, near zero, absolute) tolerance of a recorded float: platform round-off.
FLOAT_RTOL = 1e-9
#: (problem, smoothing method) pairs whose smoothed path is recorded too.
SMOOTHED = (("room_motion", "all"), ("room_inspection", "shortcut"))
@dataclass(frozen=True)
class Case:
    """One recorded run: a planner on a problem with a seed, optionally smoothed after."""

    problem: str
    planner: str
    seed: int
    iterations: int
    smooth: str | None = None

    @property
    def name(self) -> str:
        tail = f"__smooth-{self.smooth}" if self.smooth else ""
        return f"{self.problem}__{self.planner.replace(':', '-')}__{self.seed}{tail}"


def cases() -> list[Case]:
    """Every recorded case."""
    out = []
    for seed in SEEDS:
        for prob in MOTION_PROBLEMS:
            for kind, iters in MOTION_PLANNERS.items():
                out.append(Case(prob, kind, seed, iters))
            for kind in OMPL_PLANNERS:
                out.append(Case(prob, kind, seed, 20_000))
        for (kind, prob), iters in INSPECTION_BUDGETS.items():
            out.append(Case(prob, kind, seed, iters))
        for prob, method in SMOOTHED:
            kind = "rrt-connect" if prob in MOTION_PROBLEMS else "rrt-inspect"
            iters = MOTION_PLANNERS.get(kind) or INSPECTION_BUDGETS[(kind, prob)]
            out.append(Case(prob, kind, seed, iters, smooth=method))
    return out


def run_case(case: Case) -> str:
    """The canonical text of ``case``'s path file (timing fields dropped)."""
    from planner.app.registry import run_planner
    from planner.files.path_file import path_file_data
    from planner.files.problem_file import load_problem
    from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

    problem = load_problem(PROBLEMS / f"{case.problem}.json")
    options = {"max_iterations": case.iterations, "max_time_s": TIME_CAP_S, **EXTRA_OPTIONS.get(case.planner, {})}
    result = run_planner(problem, case.planner, options, case.seed)
    data = path_file_data(result, case.seed)
    if case.smooth is not None:
        smoothed, report = smooth(problem, result.path, SmoothOptions(method=SmoothMethod(case.smooth),
                                                                      max_time_s=TIME_CAP_S),
                                  rng=np.random.default_rng(case.seed))
        data["smoothed"] = {"configs": smoothed.tolist(), "report": report.to_dict(timings=False)}
    return to_text(data)


def path(case: Case) -> Path:
    """Where ``case`` is recorded."""
    return GOLDEN / f"{case.name}.json"


def to_text(data: dict[str, Any]) -> str:
    """Canonical JSON text: sorted keys, full float precision."""
    return json.dumps(without_timing(data), indent=1, sort_keys=True, allow_nan=True) + "\n"


def first_difference(got: Any, want: Any, where: str = "") -> str | None:
    """Where the JSON values ``got`` and ``want`` first differ beyond round-off (``None``: nowhere).

    Floats match within :data:`FLOAT_RTOL` (relative, or absolute near zero; NaN matches NaN);
    everything else (keys, lengths, strings, integers, booleans, ``None``) must be equal.
    """
    if isinstance(got, dict) and isinstance(want, dict):
        if sorted(got) != sorted(want):
            return f"{where or '.'}: keys {sorted(set(got) ^ set(want))} differ"
        return next((d for k in sorted(got) if (d := first_difference(got[k], want[k], f"{where}.{k}"))), None)
    if isinstance(got, list) and isinstance(want, list):
        if len(got) != len(want):
            return f"{where}: {len(got)} items against {len(want)} recorded"
        return next((d for i, (g, w) in enumerate(zip(got, want))
                     if (d := first_difference(g, w, f"{where}[{i}]"))), None)
    if isinstance(got, float) and isinstance(want, float) and not isinstance(want, bool):
        same = (math.isnan(got) and math.isnan(want)) or math.isclose(got, want, rel_tol=FLOAT_RTOL,
                                                                      abs_tol=FLOAT_RTOL)
        return None if same else f"{where}: {got!r} against {want!r} recorded"
    if type(got) is not type(want) or got != want:
        return f"{where}: {got!r} against {want!r} recorded"
    return None
