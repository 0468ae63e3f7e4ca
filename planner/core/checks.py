"""Checks shared by the options dataclasses of every layer."""

from __future__ import annotations

import numbers
from collections.abc import Iterable
from typing import Any


def require_counts(options: Any, names: Iterable[str], least: int) -> None:
    """Raise ``ValueError`` naming the first field of ``options`` in ``names`` that is not a count
    of at least ``least`` (a ``bool`` or a float is no count)."""
    for name in names:
        value = getattr(options, name)
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
