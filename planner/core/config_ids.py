"""Consecutive integer ids of exact configurations: the node numbering of graphs over configurations."""

from __future__ import annotations

import numpy as np


class ConfigIds:
    """Ids ``0, 1, 2, ...`` of configurations in the order first seen; equal means bit-for-bit equal.

    A graph that appends a node for every new configuration keeps its node numbers equal to these
    ids.
    """

    def __init__(self) -> None:
        self._ids: dict[bytes, int] = {}

    def __len__(self) -> int:
        return len(self._ids)

    def intern(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids of configurations ``(B, n)`` (radians), new ones getting the next ids.

        Returns
        -------
        ids : numpy.ndarray
            ``(B,)`` int64.
        fresh : numpy.ndarray
            Rows of ``configs`` that were new, in id order (a configuration repeated within the
            batch counts once).
        """
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        keys = [c.tobytes() for c in configs]
        fresh: list[int] = []
        for k, key in enumerate(keys):
            if key not in self._ids:
                self._ids[key] = len(self._ids)
                fresh.append(k)
        return np.array([self._ids[key] for key in keys], dtype=np.int64), np.array(fresh, dtype=np.int64)
