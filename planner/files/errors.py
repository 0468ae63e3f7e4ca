"""Errors the command line reports as one line with exit status 2."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad user input: names the file and the field at fault.

    Parameters
    ----------
    source
        The file (or other origin) of the input.
    field
        Dotted/indexed path of the offending field, e.g. ``world.obstacles[2]``; empty for the
        file as a whole.
    message
        What is wrong, in words.
    """

    def __init__(self, source: str | Path | None, field: str, message: str) -> None:
        self.source = str(source) if source is not None else "<input>"
        self.field = field
        self.message = message
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(f"{where}: {message}")
