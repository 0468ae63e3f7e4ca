"""Motion planning: joint space and samplers, goal regions, IK, trees, RRT, RRT-Connect, the OMPL adapter."""
