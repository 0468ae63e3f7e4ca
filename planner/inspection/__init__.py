"""Inspection planning: viewpoint IK, viewable-point estimates, the inspection RRT, the viewpoint tour."""
