"""What every subcommand shares: exit statuses, the parser class, output checks, formatting."""

from __future__ import annotations

import argparse
import os
import tempfile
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


def check_writable(path: str | Path | None, flag: str) -> None:
    """Refuse an output that cannot be written, before any work starts.

    The output may exist (it is then replaced atomically) but must not be a folder; its folder
    may be missing if it can be created: the nearest existing ancestor must be a folder in which
    a file can be made (tried with a temporary file, removed at once: permissions alone do not
    tell, e.g. for root or on a read-only file system).

    Raises
    ------
    InputError
        Naming the output and ``flag`` (e.g. ``-o``).
    """
    from planner.files.errors import InputError

    if path is None:
        return
    out = Path(path)
    if out.is_dir():
        raise InputError(out, flag, "is a folder, not a file")
    if out.exists() and not os.access(out, os.W_OK):
        raise InputError(out, flag, "exists and is not writable")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(out, flag, f"cannot create its folder: {parent} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise InputError(out, flag, f"cannot write in {parent} ({exc.strerror or exc})") from None


def check_writable_folder(path: str | Path, flag: str) -> None:
    """Like :func:`check_writable` for an output folder (it may exist, as a folder)."""
    from planner.files.errors import InputError

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(out, flag, "exists and is not a folder")
    check_writable(out / ".planner-write-test", flag)
