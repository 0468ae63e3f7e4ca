"""``python -m planner`` runs the command line."""

from planner.app.cli import console

console()
