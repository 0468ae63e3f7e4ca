"""The model: arm, world, metrics, validity, certified motion checks, visibility, problems, results.

Depends on numpy and shapely only (CasADi for :mod:`planner.core.symbolic`)."""
