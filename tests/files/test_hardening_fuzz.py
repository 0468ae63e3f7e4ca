"""Fuzzing the readers: a mutated problem or path file is either accepted or one InputError.

The bundled problem files (and path files made from their starts) are mutated at random —
fields deleted, retyped, re-nested or renamed, numbers scaled to extremes, the serialised bytes
truncated or corrupted — and fed to the readers from bytes (no file system, no planning, so
each example is cheap). Whatever comes back is a valid :class:`Problem` / path array, or an
:class:`InputError`; any other exception fails the test.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st

from planner.core.problem import Problem
from planner.files.errors import InputError
from planner.files.path_file import path_from_bytes
from planner.files.problem_file import problem_from_bytes, problem_from_dict

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
#: The raw JSON of every bundled problem file, by name.
SOURCES: dict[str, Any] = {p.stem: json.loads(p.read_text()) for p in sorted(PROBLEMS.glob("*.json"))}
#: Examples per property (the brief asks for >= 2000 in CI; each example takes a few ms).
FUZZ_EXAMPLES = 2000
#: Numbers a scaled field is multiplied by: extremes, signs, zero, non-finite.
FACTORS = [0, -1, 0.5, 2, 1e-300, 1e300, 1e308, 10**400, math.nan, math.inf, -math.inf]

JSON_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                         st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                         st.sampled_from([10**400, -10**400, 1e308]))
JSON_VALUES = st.recursive(JSON_SCALARS, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=4), inner, max_size=3), max_leaves=8)


def _nodes(data: Any, path: tuple = ()) -> list[tuple]:
    """Every path (a tuple of keys/indices) into nested JSON, the root included."""
    out = [path]
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        out.extend(_nodes(value, (*path, key)))
    return out


def _get(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


def _scale(value: Any, factor: float) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        try:
            return value * factor
        except OverflowError:
            return math.inf
    if isinstance(value, list):
        return [_scale(v, factor) for v in value]
    return {k: _scale(v, factor) for k, v in value.items()}


@st.composite
def mutated_tree(draw: st.DrawFn, base: Any) -> Any:
    """``base`` (a JSON tree; not changed) with 1-3 random structural or numeric mutations."""
    data = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        nodes = _nodes(data)
        # favour small subtrees: sample a node, not a depth
        path = nodes[draw(st.integers(0, len(nodes) - 1))]
        op = draw(st.sampled_from(["delete", "retype", "nest", "scale", "rename"]))
        node = _get(data, path)
        if op == "scale":
            new = _scale(node, draw(st.sampled_from(FACTORS)))
        elif op == "retype":
            new = draw(JSON_VALUES)
        elif op == "nest":
            new = draw(st.sampled_from([[node], {"x": node}, [node, node]]))
        else:
            new = None
        if not path:
            data = new if op in ("scale", "retype", "nest") else data
            continue
        parent, key = _get(data, path[:-1]), path[-1]
        if op == "delete":
            del parent[key]
        elif op == "rename" and isinstance(parent, dict):
            parent[key + draw(st.sampled_from(["_", "X", ""]))] = parent.pop(key)
        elif op != "rename":
            parent[key] = new
    return data


def _to_bytes(data: Any) -> bytes:
    return json.dumps(data, allow_nan=True).encode()


@st.composite
def corrupted(draw: st.DrawFn, raw: bytes) -> bytes:
    """``raw`` truncated, with a byte replaced, or unchanged."""
    op = draw(st.sampled_from(["truncate", "flip", "keep"]))
    if op == "keep" or not raw:
        return raw
    at = draw(st.integers(0, len(raw) - 1))
    if op == "truncate":
        return raw[:at]
    return raw[:at] + bytes([draw(st.integers(0, 255))]) + raw[at + 1:]


def _assert_problem_or_input_error(build: Any) -> None:
    try:
        problem = build()
    except InputError as exc:
        event(f"refused: {exc.message[:20]}")
        return
    event("accepted")
    assert isinstance(problem, Problem)
    assert problem.start.shape == (problem.arm.n_joints,) and np.isfinite(problem.start).all()
    assert problem.validity.first_problem(problem.start) is None


@settings(max_examples=FUZZ_EXAMPLES)
@given(data=st.data(), name=st.sampled_from(sorted(SOURCES)), as_bytes=st.booleans())
def test_mutated_problem_files_load_or_raise_input_error(data: st.DataObject, name: str,
                                                         as_bytes: bool) -> None:
    tree = data.draw(mutated_tree(SOURCES[name]))
    if as_bytes:
        raw = data.draw(corrupted(_to_bytes(tree)))
        _assert_problem_or_input_error(lambda: problem_from_bytes(raw, source="fuzz.json"))
    else:
        _assert_problem_or_input_error(lambda: problem_from_dict(tree, source="fuzz.json"))


def _path_bytes(tree: Any, fmt: str) -> bytes:
    if fmt == "json":
        return _to_bytes(tree)
    rows = tree.get("configs", []) if isinstance(tree, dict) else tree
    if fmt == "npy":
        buf = io.BytesIO()
        try:
            np.save(buf, np.asarray(rows), allow_pickle=False)
        except (ValueError, TypeError, OverflowError):  # ragged or mixed rows: save something odd
            np.save(buf, np.asarray([str(rows)[:50]]), allow_pickle=False)
        return buf.getvalue()
    lines = (" ".join(str(v) for v in row) if isinstance(row, list) else str(row)
             for row in (rows if isinstance(rows, list) else [rows]))
    return "\n".join(lines).encode()


@settings(max_examples=FUZZ_EXAMPLES)
@given(data=st.data(), name=st.sampled_from(sorted(SOURCES)), fmt=st.sampled_from(["json", "npy", "text"]))
def test_mutated_path_files_read_or_raise_input_error(data: st.DataObject, name: str, fmt: str) -> None:
    start = SOURCES[name].get("start") or SOURCES[name].get("START")
    n = len(start)
    base = {"configs": [start, [v + 0.1 for v in start], [v - 0.2 for v in start]], "cost": 1.0}
    tree = data.draw(mutated_tree(base))
    raw = data.draw(corrupted(_path_bytes(tree, fmt)))
    try:
        path = path_from_bytes(raw, n, source=f"fuzz.{fmt}", npy=fmt == "npy")
    except InputError as exc:
        event(f"refused: {exc.message[:20]}")
        return
    event("accepted")
    assert path.dtype == float and path.ndim == 2 and path.shape[1] == n and len(path) >= 1
    assert np.isfinite(path).all()
