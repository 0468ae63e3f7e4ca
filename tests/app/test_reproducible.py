"""The seed alone decides a default ``planner plan``: fresh interpreters, another hash seed, a CPU hog."""

from __future__ import annotations

import importlib
import multiprocessing as mp
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _hog() -> None:  # pragma: no cover - runs in a child process until terminated
    while True:
        pass


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_motion", "room_inspection"])
def test_same_seed_same_path_file_under_load(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(REPO / "scripts"))
    check = importlib.import_module("check_reproducible")
    problem = str(REPO / "problems" / f"{name}.json")
    hog = mp.get_context("spawn").Process(target=_hog, daemon=True)
    hog.start()
    try:
        a = check.plan_once(problem, 7, tmp_path / "a.json", hash_seed=1)
        b = check.plan_once(problem, 7, tmp_path / "b.json", hash_seed=2)
    finally:
        hog.terminate()
    assert "budget_hit" not in a  # counts, not the clock, ended every stage
    assert a == b
