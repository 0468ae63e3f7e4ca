"""Planner outputs recorded before the layout change must come out the same after it (to the
round-off of another platform: :func:`golden_cases.first_difference`)."""

from __future__ import annotations

import json
import os

import pytest
from golden_cases import Case, cases, first_difference, path, run_case

RECORD = os.environ.get("PLANNER_RECORD_GOLDEN") == "1"


@pytest.mark.slow
@pytest.mark.parametrize("case", cases(), ids=lambda c: c.name)
def test_path_file_matches_recording(case: Case) -> None:
    text = run_case(case)
    target = path(case)
    if RECORD:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    assert target.is_file(), f"no recording {target.name}; record with PLANNER_RECORD_GOLDEN=1"
    diff = first_difference(json.loads(text), json.loads(target.read_text()))
    assert diff is None, f"{case.name} differs from its recording: {diff}"
