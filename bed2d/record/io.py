"""File helpers shared by every stage that writes: atomic writes, JSON-safe numbers, CSV columns.

>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     with atomic_write(pathlib.Path(d) / "new" / "a.txt") as fh:
...         _ = fh.write("x")
...     sorted(p.name for p in pathlib.Path(d, "new").iterdir())
['a.txt']
>>> nan_to_none({"d1": float("nan"), "k": 1.0})
{'d1': None, 'k': 1.0}
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from pathlib import Path

import numpy as np


def read_columns(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a CSV file with a header row, by name."""
    with open(path, newline="") as fh:
        header = next(csv.reader(fh))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


class atomic_write:
    """Open a temporary file beside ``path``; on success rename it over ``path``, else remove it.

    The folder of ``path`` is made if it does not exist.
    """

    def __init__(self, path: str | Path, mode: str = "w", newline: str | None = None):
        self.path = Path(path)
        self.mode = mode
        self.newline = newline

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        self.fh = os.fdopen(fd, self.mode, newline=self.newline) if "b" not in self.mode else os.fdopen(fd, self.mode)
        return self.fh

    def __exit__(self, exc_type, exc, tb):
        self.fh.close()
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            os.unlink(self.tmp)
        return False


def nan_to_none(obj):
    """Replace non-finite floats by None, so that the JSON is standard (NaN is not JSON)."""
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [nan_to_none(v) for v in obj]
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
