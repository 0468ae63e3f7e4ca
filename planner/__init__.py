"""Motion and inspection planning for planar multi-link arms among polygon obstacles."""

from planner.arm import Arm
from planner.metrics import Metric, distance, path_cost
from planner.problem import Goal, Inspection, Problem, load_problem
from planner.world import World

__all__ = ["Arm", "Goal", "Inspection", "Metric", "Problem", "World", "distance", "load_problem",
           "path_cost"]
__version__ = "0.1.0"
