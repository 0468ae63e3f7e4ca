"""Reading untrusted input files: bounded size, strict UTF-8, strict JSON.

Every reader of :mod:`planner.files` goes through these functions, so a hostile or broken file
gives one :class:`~planner.files.errors.InputError` instead of a traceback:

* files larger than :data:`MAX_INPUT_BYTES` are refused before they are read;
* text must be UTF-8 (a leading byte-order mark is allowed);
* JSON must be standard JSON: duplicate keys, integer literals too long for a double and nesting
  deeper than :data:`MAX_DEPTH` are refused here. ``NaN``/``Infinity`` literals and float literals
  that overflow (``1e999``) parse to non-finite floats, which every field reader refuses with
  the field's name (numbers must be finite), and integers too large for a double are refused by
  the field readers too.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from planner.files.errors import InputError

#: Largest input file read (bytes); bigger files are refused before reading.
MAX_INPUT_BYTES = 64 * 1024 * 1024

#: Deepest nesting of JSON arrays and objects accepted (problem files need 5 levels).
MAX_DEPTH = 32

#: Largest joint or heading angle accepted in a file (radians, in magnitude). Beyond it an angle
#: is a unit mistake, and sums of such angles overflow to infinity in forward kinematics.
MAX_ANGLE_RAD = 1e6

#: Longest integer literal parsed (digits); a double holds at most 309 integer digits, and Python
#: refuses to parse integers of more than 4300 digits.
MAX_INT_DIGITS = 320

_UTF8_BOM = b"\xef\xbb\xbf"


class _RefusedError(ValueError):
    """Raised by the JSON parser hooks; turned into an :class:`InputError` by :func:`parse_json`."""


def read_input_bytes(path: str | Path) -> bytes:
    """The bytes of ``path``, refused when it is unreadable or larger than :data:`MAX_INPUT_BYTES`.

    The size is checked before reading (and again while reading, for files whose size the file
    system does not know, such as pipes).
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_INPUT_BYTES:
            raise InputError(path, "", f"file too large ({size} bytes; at most {MAX_INPUT_BYTES} are read)")
        with path.open("rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise InputError(path, "", f"cannot read file ({exc.strerror or exc})") from None
    if len(data) > MAX_INPUT_BYTES:
        raise InputError(path, "", f"file too large (more than {MAX_INPUT_BYTES} bytes)")
    return data


def decode_text(source: str | Path, data: bytes) -> str:
    """``data`` as UTF-8 text (a leading byte-order mark is dropped)."""
    if data.startswith(_UTF8_BOM):
        data = data[len(_UTF8_BOM):]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(source, "", f"not UTF-8 text (invalid byte 0x{data[exc.start]:02x} at offset "
                                     f"{exc.start})") from None


def parse_json(source: str | Path, text: str) -> Any:
    """Strict JSON: see the module docstring for what is refused."""
    try:
        data = json.loads(text, parse_int=_bounded_int, object_pairs_hook=_unique_keys)
    except _RefusedError as exc:
        raise InputError(source, "", str(exc)) from None
    except json.JSONDecodeError as exc:
        raise InputError(source, "", f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(source, "", f"JSON nested too deeply (at most {MAX_DEPTH} levels)") from None
    if _depth(data) > MAX_DEPTH:
        raise InputError(source, "", f"JSON nested too deeply (at most {MAX_DEPTH} levels)")
    return data


def _bounded_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise _RefusedError(f"integer with {digits} digits overflows (not a finite double)")
    return int(text)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _RefusedError(f"duplicate key {key[:40]!r} in an object")
        out[key] = value
    return out


def _depth(data: Any) -> int:
    """Nesting depth of parsed JSON (a scalar is 0), without recursion."""
    deepest = 0
    stack = [(data, 1)] if isinstance(data, (list, dict)) else []
    while stack:
        node, level = stack.pop()
        deepest = max(deepest, level)
        if level > MAX_DEPTH:
            break
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, level + 1) for c in children if isinstance(c, (list, dict)))
    return deepest
