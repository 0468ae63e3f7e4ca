"""Motion and inspection planning for planar multi-link arms among polygon obstacles.

The documented public names; the layers behind them are ``planner.core`` (the model),
``planner.files`` (file formats), ``planner.motion`` and ``planner.inspection`` (planners),
``planner.post`` (post-processing) and ``planner.app`` (registry, pipeline, experiments, pictures,
command line).
"""

from planner.app.pipeline import Outcome, plan
from planner.app.registry import PlannerKind, run_planner
from planner.core.arm import Arm
from planner.core.metrics import Metric, distance, path_cost
from planner.core.pathcheck import PathReport, check_path
from planner.core.problem import Goal, Inspection, Problem
from planner.core.result import PlanResult, Status
from planner.core.world import World
from planner.files.errors import InputError
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

__all__ = ["Arm", "Goal", "InputError", "Inspection", "Metric", "Outcome", "PathReport", "PlanResult",
           "PlannerKind", "Problem", "Status", "World", "check_path", "distance", "load_problem", "path_cost",
           "plan", "read_path", "run_planner"]
__version__ = "0.1.0"
