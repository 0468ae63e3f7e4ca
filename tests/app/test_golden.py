"""Planner outputs recorded before the layout change must come out byte-identical after it."""

from __future__ import annotations

import os

import pytest
from golden_cases import Case, cases, path, run_case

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
    assert text == target.read_text(), f"{case.name} differs from its recording"
