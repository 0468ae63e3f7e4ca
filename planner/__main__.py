"""``python -m planner`` runs the command line."""

import sys

from planner.app.cli import main

sys.exit(main())
