"""A run on disk: ``trajectory.csv`` and ``run.json``, readable without bed2d (and without pymunk).

>>> import tempfile, numpy as np
>>> from bed2d.trajectory import Trajectory
>>> t = np.linspace(0, 0.01, 11)
>>> traj = Trajectory(t=t, z=-t, v=-np.ones(11), a=np.zeros(11), f_contact=np.zeros(11), x=np.zeros(11),
...                   mass=1.0, diameter=0.01, height=0.05, rest_speed=0.001, smoothing_time=0.004)
>>> run = Run(config=Config(), trajectory=traj)
>>> with tempfile.TemporaryDirectory() as d:
...     _ = run.save(d)
...     back = Run.load(d)
>>> bool(np.allclose(back.trajectory.z, traj.z))
True
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from .spec import G, Config
from .trajectory import COLUMNS, SUMMARY_UNITS, UNITS, DropSummary, Trajectory

TRAJECTORY_FILE = "trajectory.csv"
RUN_FILE = "run.json"


def versions() -> dict[str, str]:
    """Versions of bed2d, pymunk (if installed), numpy and Python."""
    out = {}
    for name in ("bed2d", "pymunk", "numpy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    return out


@dataclass
class Run:
    """One drop: its configuration, trajectory and summary, with provenance."""

    config: Config
    trajectory: Trajectory
    bed_stats: dict = field(default_factory=dict)
    wall_time: float = float("nan")
    steps: int = 0
    versions: dict = field(default_factory=versions)

    @property
    def summary(self) -> DropSummary:
        return self.trajectory.summary()

    @property
    def status(self) -> str:
        return self.trajectory.status

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_json(self) -> dict:
        s = self.summary
        d = self.config.projectile.diameter
        return {
            "status": self.status,
            "partial": self.status.startswith("failed"),
            **s.to_dict(),
            "dimensionless": s.dimensionless(),
            "units": {**SUMMARY_UNITS, "trajectory": UNITS},
            "projectile_mass": self.trajectory.mass,
            "scales": {"D_b": d, "T_c": math.sqrt(d / G), "V_c": math.sqrt(G * d), "g": G},
            "seed": self.config.bed.seed,
            "config": self.config.to_dict(),
            "bed": self.bed_stats,
            "versions": self.versions,
            "wall_time": self.wall_time,
            "steps": self.steps,
        }

    def save(self, directory: str | Path) -> Path:
        """Write trajectory.csv and run.json into ``directory``, each atomically."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        traj = self.trajectory
        data = np.column_stack([getattr(traj, c) for c in COLUMNS])
        with atomic_write(directory / TRAJECTORY_FILE) as fh:
            np.savetxt(fh, data, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.10g")
        with atomic_write(directory / RUN_FILE) as fh:
            fh.write(json.dumps(nan_to_none(self.to_json()), indent=2) + "\n")
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> "Run":
        directory = Path(directory)
        meta = json.loads((directory / RUN_FILE).read_text())
        columns = read_columns(directory / TRAJECTORY_FILE)
        cfg = Config.from_dict(meta["config"])
        traj = Trajectory(t=columns["t"], z=columns["z"], v=columns["v"], a=columns["a"],
                          f_contact=columns["f_contact"], x=columns.get("x", np.zeros_like(columns["t"])),
                          a_smooth=columns.get("a_smooth"), mass=meta["projectile_mass"],
                          diameter=cfg.projectile.diameter, height=cfg.drop.height,
                          rest_speed=cfg.drop.rest_speed, smoothing_time=cfg.drop.smoothing_time,
                          status=meta["status"])
        return cls(config=cfg, trajectory=traj, bed_stats=meta.get("bed", {}),
                   wall_time=meta.get("wall_time") or float("nan"), steps=meta.get("steps", 0),
                   versions=meta.get("versions", {}))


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

    def __init__(self, path: str | Path, mode: str = "w"):
        self.path = Path(path)
        self.mode = mode

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        self.fh = os.fdopen(fd, self.mode)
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
