"""Shared fixtures and the hypothesis profile of the test suite.

Hypothesis runs the ``ci`` profile by default: derandomised (the same examples every run), no
example database written into the repository, no per-example deadline (the machine is shared
and timings are noisy). ``HYPOTHESIS_PROFILE=thorough`` runs many more examples.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from planner.core.problem import Problem
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "problems"
#: The public course map files live next to the repository, never inside it.
COURSE_MAPS = REPO.parent / "shared" / "course-maps"

settings.register_profile(
    "ci",
    max_examples=60,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough",
    max_examples=2000,
    derandomize=False,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def problems_dir() -> Path:
    """The bundled ``problems/`` folder."""
    return PROBLEMS


@pytest.fixture(scope="session")
def course_maps() -> Path:
    """The folder with the course map files (the test is skipped when it is absent)."""
    if not (COURSE_MAPS / "map_mp.json").is_file() or not (COURSE_MAPS / "map_ip.json").is_file():
        pytest.skip(f"course map files not found in {COURSE_MAPS}")
    return COURSE_MAPS


@pytest.fixture(scope="session")
def room_motion() -> Problem:
    """``problems/room_motion.json`` (loaded once per session; problems are immutable)."""
    return load_problem(PROBLEMS / "room_motion.json")


@pytest.fixture(scope="session")
def room_inspection() -> Problem:
    """``problems/room_inspection.json``."""
    return load_problem(PROBLEMS / "room_inspection.json")


@pytest.fixture(scope="session")
def cluttered_motion() -> Problem:
    """``problems/cluttered_motion.json``."""
    return load_problem(PROBLEMS / "cluttered_motion.json")


@pytest.fixture(scope="session")
def snake_inspection() -> Problem:
    """``problems/snake_inspection.json``."""
    return load_problem(PROBLEMS / "snake_inspection.json")
