"""The one atomic writer: JSON and text outputs go to a temporary file in the target folder and
are renamed into place, so a reader never sees a partial file and an existing one is replaced
whole or not at all."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

#: Mode of written files before the umask (as ``open`` would create them).
_DEFAULT_MODE = 0o666


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` via a temporary file and a rename."""
    path = Path(path)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    write_text_atomic(path, text)


@contextlib.contextmanager
def atomic_output(out_path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``out_path`` (same suffix); rename it over ``out_path`` on success.

    The temporary file gets the usual mode (``0o666`` less the umask). It is removed when the
    body raises, so a failed write leaves any existing file untouched.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out_path.stem}.", suffix=out_path.suffix, dir=out_path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, _DEFAULT_MODE & ~_umask())  # mkstemp makes 0600
        yield Path(tmp)
        os.replace(tmp, out_path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and Enums made plain JSON; non-finite
    floats become ``None`` (JSON has no infinity)."""
    if isinstance(value, Enum):
        return json_ready(value.value)
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
