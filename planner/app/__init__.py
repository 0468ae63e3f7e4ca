"""The application: planner registry, plan pipeline, experiments, pictures, progress, command line."""
