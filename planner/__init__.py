"""Motion and inspection planning for planar multi-link arms among polygon obstacles."""

from planner.core.arm import Arm
from planner.core.metrics import Metric, distance, path_cost
from planner.core.problem import Goal, Inspection, Problem
from planner.core.world import World
from planner.files.problem_file import load_problem

__all__ = ["Arm", "Goal", "Inspection", "Metric", "Problem", "World", "distance", "load_problem",
           "path_cost"]
__version__ = "0.1.0"
