"""Run records of an experiment: the ``runs.jsonl`` log, run keys, comparison without timings.

A *record* is the JSON-ready dictionary of one run (see :func:`planner.app.experiments.run_one`).
Records stream to ``runs.jsonl`` as runs finish, one flushed line each (:class:`RecordLog`), so
an interrupted grid keeps every finished run; a re-run of the same grid into the same folder
skips the runs whose key (:func:`run_key`: problem, setting, seed) is already there.

Two records of the same run agree in every field except :data:`TIMING_FIELDS` and
:data:`PLACE_FIELDS` (and the times inside ``progress``): :func:`comparable` drops those, which
is how the tests show that a grid gives the same records sequentially, in a local pool and on a
Dask cluster.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

log = logging.getLogger(__name__)

#: Record fields holding wall-clock or CPU measurements (seconds).
TIMING_FIELDS = ("time_s", "cpu_s", "post_time_s", "first_solution_s")
#: Record fields naming where a run ran.
PLACE_FIELDS = ("worker", "host")
#: Status of a record whose run could not finish (its worker died twice, or the run raised).
ERROR_STATUS = "error"
#: Name of the per-run records file.
RUNS_FILE = "runs.jsonl"
#: Fields of a record that must match between a grid and the records already in its folder.
COMPAT_FIELDS = ("options", "post", "problem_digest")

RunKey = tuple[str, str, int]


def run_key(record: Mapping[str, Any]) -> RunKey:
    """The identity of a run: ``(problem, setting, seed)``."""
    return (str(record["problem"]), str(record["setting"]), int(record["seed"]))


def comparable(record: Mapping[str, Any]) -> dict[str, Any]:
    """``record`` without timing and place fields; ``progress`` keeps its ``[coverage, cost]``."""
    out = {k: v for k, v in record.items() if k not in TIMING_FIELDS and k not in PLACE_FIELDS}
    if out.get("progress") is not None:
        out["progress"] = [list(entry[1:]) for entry in out["progress"]]
    return out


def is_error(record: Mapping[str, Any]) -> bool:
    """Whether the record stands for a run that could not finish."""
    return record.get("status") == ERROR_STATUS


def latest(records: Iterable[Mapping[str, Any]]) -> dict[RunKey, Mapping[str, Any]]:
    """The last record of every run key (a resumed grid re-runs errors and appends the new record)."""
    out: dict[RunKey, Mapping[str, Any]] = {}
    for r in records:
        out[run_key(r)] = r
    return out


def to_line(record: Mapping[str, Any]) -> str:
    """One JSON line (sorted keys, no NaN)."""
    return json.dumps(record, sort_keys=True, allow_nan=False) + "\n"


def records_jsonl(records: Sequence[Mapping[str, Any]]) -> str:
    """One JSON object per line."""
    return "".join(to_line(r) for r in records)


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """Read a ``runs.jsonl`` file; an unfinished last line (a killed writer) is skipped."""
    out = []
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            if not line.endswith("\n"):
                log.warning("%s: line %d is unfinished (the writer was killed); skipped", path, lineno)
                break
            out.append(json.loads(line))
    return out


class RecordLog:
    """Append-only ``runs.jsonl``: every :meth:`append` writes one line and flushes it.

    Opening an existing log drops an unfinished last line (so the next record starts on a line
    of its own) and keeps everything else.

    Parameters
    ----------
    path
        The log file; its folder is created if needed.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh: IO[str] | None = None

    def existing(self) -> list[dict[str, Any]]:
        """The records already in the log (none if it does not exist)."""
        return read_records(self.path) if self.path.is_file() else []

    def open(self) -> RecordLog:
        """Open for appending (after cutting an unfinished last line)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.is_file():
            _cut_unfinished_line(self.path)
        self._fh = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        return self

    def append(self, record: Mapping[str, Any]) -> None:
        """Write one record as one line and flush it to the operating system."""
        if self._fh is None:
            raise RuntimeError("RecordLog.append before open()")
        self._fh.write(to_line(record))
        self._fh.flush()

    def close(self) -> None:
        """Flush to disk and close."""
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None

    def __enter__(self) -> RecordLog:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cut_unfinished_line(path: Path) -> None:
    """Truncate ``path`` after its last newline (a writer killed mid-line leaves a fragment)."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        log.warning("%s: dropping an unfinished last line (%d bytes)", path, len(data) - keep)
        with open(path, "r+b") as fh:
            fh.truncate(keep)


def incompatible(old: Mapping[str, Any], new: Mapping[str, Any]) -> str | None:
    """The first of :data:`COMPAT_FIELDS` in which two records of one run key differ, else ``None``."""
    for name in COMPAT_FIELDS:
        if old.get(name) != new.get(name):
            return name
    return None
