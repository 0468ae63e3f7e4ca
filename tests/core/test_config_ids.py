"""ConfigIds: consecutive ids of exact configurations."""

from __future__ import annotations

import numpy as np

from planner.core.config_ids import ConfigIds


def test_ids_are_consecutive_in_first_seen_order_and_stable() -> None:
    table = ConfigIds()
    a, b, c = np.array([0.1, 0.2]), np.array([0.3, 0.4]), np.array([0.5, 0.6])
    ids, fresh = table.intern(np.array([a, b, a]))
    assert ids.tolist() == [0, 1, 0] and fresh.tolist() == [0, 1]  # a repeated row counts once
    ids, fresh = table.intern(np.array([c, b]))
    assert ids.tolist() == [2, 1] and fresh.tolist() == [0]
    assert len(table) == 3
    ids, fresh = table.intern(a)  # one configuration (n,)
    assert ids.tolist() == [0] and fresh.size == 0


def test_equal_means_bit_for_bit() -> None:
    table = ConfigIds()
    ids, _ = table.intern(np.array([[0.1, 0.2], [0.1 + 1e-18, 0.2], [np.nextafter(0.1, 1.0), 0.2]]))
    assert ids.tolist() == [0, 0, 1]  # 0.1 + 1e-18 rounds to 0.1; the next float is another configuration
