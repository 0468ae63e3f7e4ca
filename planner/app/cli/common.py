"""What every subcommand shares: exit statuses, the parser class, small formatting helpers."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from planner.core.metrics import Metric

EXIT_OK, EXIT_INVALID, EXIT_INPUT = 0, 1, 2
#: Decimals a cost is printed with, per metric (workspace units vs radians).
COST_DIGITS = {Metric.JOINTS: 1, Metric.EE: 1, Metric.CSPACE: 3}
#: Unit suffix of a printed cost, per metric.
COST_UNIT = {Metric.JOINTS: "", Metric.EE: "", Metric.CSPACE: " rad"}
#: Order in which costs are listed after the problem's own.
COST_ORDER = (Metric.JOINTS, Metric.CSPACE, Metric.EE)


class Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line on bad usage (its default, made explicit)."""

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main()
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def fmt_point(p: np.ndarray) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f})"


def short_list(items: list[int], limit: int = 12) -> str:
    """``[a, b, ...]`` with at most ``limit`` items shown."""
    shown = ", ".join(str(v) for v in items[:limit])
    return f"[{shown}{', ...' if len(items) > limit else ''}]"



def same_file(a: str, b: str) -> bool:
    """Whether two paths name the same file (also when neither exists yet)."""
    pa, pb = Path(a), Path(b)
    if pa.exists() and pb.exists():
        return pa.samefile(pb)
    return pa.resolve() == pb.resolve()
