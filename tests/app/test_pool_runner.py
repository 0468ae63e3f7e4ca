"""The local pool's accounting of dying workers, on a simulated pool (fast, no processes).

A worker's death breaks the whole :class:`concurrent.futures.ProcessPoolExecutor`: every run in
flight is lost, and which of them killed it is unknown. The simulated pool does exactly that:
when a killing item is in flight, the next wait breaks every future in flight.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, Future
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import pytest

from planner.app import runners
from planner.app.runners import ATTEMPTS, IDLE_RESTARTS, Failed, PoolRunner

#: Waits a simulated run takes (a run spans several polls, as real ones do).
STEPS = 2


class _FakePool:
    """Every run takes :data:`STEPS` waits. A run in ``killers`` then breaks every future in
    flight; any other run then finishes with ``fn(item)``."""

    def __init__(self, killers: set[int], broken: bool = False) -> None:
        self.killers = killers
        #: A pool that broke while idle: every submission raises, as the real one's does.
        self.broken = broken
        self.flight: list[list[Any]] = []  # [future, fn, item, waits left]
        self.submitted: list[Any] = []     # every item accepted, in order
        self.beside: list[set[int]] = []   # the items in flight at every break

    def submit(self, fn: Any, item: Any) -> Future:
        if self.broken:
            raise BrokenProcessPool("a worker died while idle")
        fut: Future = Future()
        self.submitted.append(item)
        self.flight.append([fut, fn, item, STEPS])
        return fut

    def step(self) -> None:
        for run in self.flight:
            run[3] -= 1
        if any(item in self.killers and left <= 0 for _, _, item, left in self.flight):
            self.beside.append({item for _, _, item, _ in self.flight})
            for fut, *_ in self.flight:
                fut.set_exception(BrokenProcessPool("a worker died"))
            self.flight.clear()
            return
        for run in [r for r in self.flight if r[3] <= 0]:
            self.flight.remove(run)
            run[0].set_result(run[1](run[2]))


@pytest.fixture()
def fake(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    state: dict[str, Any] = {"killers": set(), "pools": [], "broken_first": 0}

    def start(self: PoolRunner) -> _FakePool:
        self._pool = _FakePool(state["killers"], broken=len(state["pools"]) < state["broken_first"])
        state["pools"].append(self._pool)
        return self._pool

    def wait(fs: Any, timeout: float, return_when: str) -> tuple[set[Future], set[Future]]:
        assert return_when == FIRST_COMPLETED
        state["pools"][-1].step()
        done = {f for f in fs if f.done()}
        return done, set(fs) - done

    monkeypatch.setattr(PoolRunner, "_start", start)
    monkeypatch.setattr(PoolRunner, "close", lambda self: setattr(self, "_pool", None))
    monkeypatch.setattr(runners, "wait", wait)
    return state


@pytest.mark.parametrize("killers", [{1}, {1, 3}, {0, 5}, {2, 3}])
def test_only_the_killers_fail(fake: dict[str, Any], killers: set[int]) -> None:
    fake["killers"] |= killers
    outcomes = dict(PoolRunner(2).map(lambda x: x * 10, list(range(6))))
    assert sorted(outcomes) == list(range(6))  # every run reported, once
    for i, out in outcomes.items():
        if i in killers:
            assert isinstance(out, Failed) and f"died {ATTEMPTS} times" in out.reason
        else:
            assert out == i * 10
    beside = [b for pool in fake["pools"] for b in pool.beside]
    assert any(len(b) > 1 for b in beside)  # innocent runs were lost beside a killer ...
    for k in killers:  # ... and every killer died alone at last
        assert [b for b in beside if k in b][-1] == {k}


@pytest.mark.parametrize("broken_first", [1, 2])
def test_a_pool_broken_while_idle_is_replaced_without_losing_or_charging_a_run(
        fake: dict[str, Any], broken_first: int) -> None:
    fake["broken_first"] = broken_first
    runner = PoolRunner(2)
    runner._start()  # a pool from an earlier map, broken since (a worker killed between runs)
    outcomes = list(runner.map(lambda x: x * 10, list(range(5))))
    assert sorted(outcomes) == [(i, i * 10) for i in range(5)]  # every run reported once, none failed
    assert len(fake["pools"]) == broken_first + 1 and not fake["pools"][-1].broken
    assert sorted(fake["pools"][-1].submitted) == list(range(5))  # each submitted once: none charged


def test_pools_that_keep_breaking_before_any_run_are_an_error(fake: dict[str, Any]) -> None:
    fake["broken_first"] = 100
    with pytest.raises(BrokenProcessPool):
        dict(PoolRunner(2).map(lambda x: x, [1, 2]))
    assert len(fake["pools"]) == IDLE_RESTARTS + 1  # bounded: no endless restarts
