"""The golden recordings' comparison: platform round-off passes, any change of behaviour fails."""

from __future__ import annotations

import math

import pytest
from golden_cases import FLOAT_RTOL, first_difference

RECORDED = {"configs": [[0.5, -1.25], [2.0, 3.0e-17]], "cost": 1758.1088326205304, "status": "solved",
            "iterations": 3, "extra": {"budget_hit": None, "ok": True, "gap": math.nan}}


def _copy(value):
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return [_copy(v) for v in value] if isinstance(value, list) else value


def test_an_identical_run_matches() -> None:
    assert first_difference(_copy(RECORDED), RECORDED) is None


def test_round_off_of_another_platform_matches() -> None:
    got = _copy(RECORDED)
    got["cost"] = 1758.10883262053                 # the last digits, as on an AVX-512 machine
    got["configs"][0][1] = -1.25 + 2.2e-15
    got["configs"][1][1] = -4.0e-17                # near zero: absolute tolerance
    assert first_difference(got, RECORDED) is None


@pytest.mark.parametrize("change, where", [
    (lambda d: d["configs"][0].__setitem__(0, 0.5 * (1.0 + 100 * FLOAT_RTOL)), ".configs[0][0]"),
    (lambda d: d["configs"].append([0.0, 0.0]), ".configs"),
    (lambda d: d.__setitem__("iterations", 4), ".iterations"),
    (lambda d: d.__setitem__("status", "timeout"), ".status"),
    (lambda d: d["extra"].__setitem__("ok", False), ".extra.ok"),
    (lambda d: d["extra"].__setitem__("budget_hit", "time"), ".extra.budget_hit"),
    (lambda d: d["extra"].__setitem__("gap", 0.0), ".extra.gap"),
    (lambda d: d.__setitem__("cost", 1758), ".cost"),     # an int where a float was recorded
    (lambda d: d.__setitem__("new_field", 1), "keys"),
])
def test_a_change_of_behaviour_is_named(change, where: str) -> None:
    got = _copy(RECORDED)
    change(got)
    diff = first_difference(got, RECORDED)
    assert diff is not None and where in diff
