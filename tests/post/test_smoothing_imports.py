"""Importing the smoothing pipeline must not load OMPL (only its ``ompl`` method needs it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

#: Imports smoothing in a fresh interpreter and prints every loaded module from the OMPL package.
PROBE = """
import sys
import planner.post.smoothing
print(sorted(m for m in sys.modules if m == "ompl" or m.startswith("ompl.")))
"""


def test_importing_smoothing_leaves_ompl_unloaded():
    done = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO, capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.strip() == "[]", done.stdout
