"""Path files: reading the formats users have, and the path-file JSON object of a result.

Readers accept

* our JSON path file: an object with ``configs`` (list of configurations) and any other fields;
* a bare JSON list of configurations;
* a ``.npy`` array of shape ``(N, n)``;
* course text: one configuration per line, comma- or space-separated (blank lines and lines
  starting with ``#`` are skipped).

Outputs are written with :mod:`planner.files.atomic`.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.files.atomic import json_ready
from planner.files.errors import InputError
from planner.files.json_input import MAX_ANGLE_RAD, decode_text, parse_json, read_input_bytes

if TYPE_CHECKING:
    from planner.core.result import PlanResult


#: Path-file fields holding wall-clock measurements: the only ones that differ between two
#: runs with the same seed.
TIMING_FIELDS = ("time_s", "smooth_time_s", "first_solution_s", "progress", "build_time_s", "solve_time_s",
                 "times", "stage_times")


def without_timing(value: Any) -> Any:
    """A path-file object (or any part of one) without :data:`TIMING_FIELDS`, at any depth: what
    two runs with the same seed must agree on."""
    if isinstance(value, dict):
        return {k: without_timing(v) for k, v in value.items() if k not in TIMING_FIELDS}
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value


def read_path(path: str | Path, n_joints: int) -> np.ndarray:
    """Read a path file as an ``(N, n_joints)`` float array (radians).

    Raises
    ------
    InputError
        Unreadable, too large or non-UTF-8 file, unknown content, not strict JSON (see
        :mod:`planner.files.json_input`), non-finite values, angles beyond
        :data:`~planner.files.json_input.MAX_ANGLE_RAD`, wrong arity or an empty path.
    """
    path = Path(path)
    return path_from_bytes(read_input_bytes(path), n_joints, source=str(path), npy=path.suffix.lower() == ".npy")


def path_from_bytes(data: bytes, n_joints: int, source: str = "<input>", npy: bool = False) -> np.ndarray:
    """Read the bytes of a path file (see :func:`read_path`); ``npy``: the bytes are a ``.npy`` file.

    Raises
    ------
    InputError
        As :func:`read_path`.
    """
    src = source
    if npy:
        return _from_npy(src, data, n_joints)
    text = decode_text(src, data)
    if text.lstrip().startswith(("{", "[")):
        parsed = parse_json(src, text)
        field = ""
        if isinstance(parsed, dict):
            if "configs" not in parsed:
                raise InputError(src, "configs", "missing")
            parsed, field = parsed["configs"], "configs"
        return _from_json(src, field, parsed, n_joints)
    return _from_text(src, text, n_joints)


def _from_npy(src: str, data: bytes, n_joints: int) -> np.ndarray:
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:
        # np.load parses the header with ast/tokenize and reports a bad header or payload with
        # ValueError, SyntaxError, tokenize.TokenError, EOFError, OSError, ...: all mean "not a
        # readable .npy array"
        raise InputError(src, "", f"cannot read .npy array ({str(exc)[:200]})") from None
    if not isinstance(arr, np.ndarray):
        raise InputError(src, "", "expected one .npy array")
    return _check(src, "", np.asarray(arr, dtype=float) if arr.dtype.kind in "fiu" else arr, n_joints)


def _from_text(src: str, text: str, n_joints: int) -> np.ndarray:
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise InputError(src, f"line {lineno}", f"not a list of numbers: {line[:40]!r}") from None
        if len(rows[-1]) != n_joints:
            raise InputError(src, f"line {lineno}", f"expected {n_joints} joint angles, got {len(rows[-1])}")
    return _check(src, "", np.array(rows, dtype=float).reshape(-1, n_joints), n_joints)


def _from_json(src: str, field: str, data: Any, n_joints: int) -> np.ndarray:
    if not isinstance(data, list):
        raise InputError(src, field, "expected a list of configurations")
    for i, row in enumerate(data):
        name = f"{field}[{i}]" if field else f"[{i}]"
        if not isinstance(row, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in row
        ):
            raise InputError(src, name, "expected a list of numbers")
        if len(row) != n_joints:
            raise InputError(src, name, f"expected {n_joints} joint angles, got {len(row)}")
        if not all(math.isfinite(v) for v in row):
            raise InputError(src, name, "values must be finite")
    return _check(src, field, np.array(data, dtype=float).reshape(-1, n_joints), n_joints)


def _check(src: str, field: str, arr: np.ndarray, n_joints: int) -> np.ndarray:
    if arr.dtype.kind not in "f":
        raise InputError(src, field, f"expected numbers, got array of {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != n_joints:
        raise InputError(src, field, f"expected shape (N, {n_joints}), got {arr.shape}")
    if len(arr) == 0:
        raise InputError(src, field, "the path is empty")
    if not np.isfinite(arr).all():
        raise InputError(src, field, "values must be finite")
    if np.abs(arr).max() > MAX_ANGLE_RAD:
        row = int(np.nonzero(np.abs(arr).max(axis=1) > MAX_ANGLE_RAD)[0][0])
        raise InputError(src, f"{field}[{row}]",
                         f"angle out of range (at most {MAX_ANGLE_RAD:g} rad in magnitude)")
    return arr


def path_file_data(result: PlanResult, seed: int | None = None) -> dict[str, Any]:
    """The path-file JSON object of a planning result.

    Fields: ``configs``, ``cost`` (in ``cost_metric``, the problem's; ``null`` without a path), ``coverage``,
    ``seen``, ``status``, ``time_s``, ``seed``, ``planner`` (``name`` plus every option),
    ``iterations``, ``tree_size``, ``reason``, for inspection planners ``new_seen`` (per waypoint,
    the indices of the points first seen there) and, when the planner reports any, ``extra``.
    Two runs with the same seed give the same object except :data:`TIMING_FIELDS`.
    """
    data: dict[str, Any] = {
        "configs": np.asarray(result.path, dtype=float).tolist(),
        "cost": result.cost,
        "cost_metric": result.cost_metric.value,
        "coverage": result.coverage,
        "seen": [int(i) for i in result.seen],
        "status": result.status.value,
        "time_s": result.time_s,
        "seed": seed,
        "planner": {"name": result.planner, **result.options},
        "iterations": result.iterations,
        "tree_size": result.tree_size,
        "reason": result.reason,
    }
    extra = dict(result.extra)
    if "new_seen" in extra:  # per-waypoint indices of the points first seen there
        data["new_seen"] = extra.pop("new_seen")
    if extra:
        data["extra"] = extra
    return json_ready(data)
