"""The certification campaign (``scripts/certify.py``) in small: 50 planner runs over every
planner of the registry, each path re-checked in reference mode; none may be invalid."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: Runs in the test-suite version of the campaign (the full one plans 1000+).
RUNS = 50


@pytest.mark.slow
def test_fifty_planned_paths_pass_the_reference_check(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(REPO / "scripts"))  # worker processes import it by name too
    certify = importlib.import_module("certify")
    problems = [REPO / "problems" / f"{name}.json" for name in ("room_motion", "cluttered_motion", "room_inspection")]
    summary = certify.campaign(problems, RUNS, workers=1, post=None, inspection_seeds=1)
    assert summary["runs"] >= RUNS
    assert summary["errors"] == []
    assert summary["invalid"] == 0, summary["invalid_runs"]
    assert summary["validity_disagreements"] == 0 and summary["goal_disagreements"] == 0
    assert summary["paths"] >= 0.6 * summary["runs"]  # most runs find a path: the check has teeth
    assert summary["min_clearance"] is not None and summary["min_clearance"] > 0.0
    from planner.app.registry import REGISTRY

    assert set(summary["planners"]) == set(REGISTRY)
