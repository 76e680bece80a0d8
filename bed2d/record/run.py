"""A run on disk: ``trajectory.csv`` and ``run.json``, readable without bed2d (and without pymunk).

>>> import tempfile, numpy as np
>>> from bed2d.record import Run, Trajectory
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
import platform
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata
from pathlib import Path

import numpy as np

from ..spec import Config
from .io import atomic_write, nan_to_none, read_columns
from .trajectory import COLUMNS, SUMMARY_UNITS, UNITS, DropSummary, Trajectory

TRAJECTORY_FILE = "trajectory.csv"
RUN_FILE = "run.json"


def versions() -> dict[str, str]:
    """Versions of bed2d, pymunk (if installed), numpy and Python (a fresh dict each call)."""
    return dict(_installed_versions())


@cache
def _installed_versions() -> tuple[tuple[str, str], ...]:
    """Looked up once a process: every run and every run key asks."""
    out = []
    for name in ("bed2d", "pymunk", "numpy"):
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, "not installed"))
    return (*out, ("python", platform.python_version()))


@dataclass
class Run:
    """One drop: its configuration, trajectory and summary, with provenance."""

    config: Config
    trajectory: Trajectory
    bed_stats: dict = field(default_factory=dict)
    wall_time: float = float("nan")
    steps: int = 0
    iterations: int = 0     # solver iterations per step the drop ran (solver.iterations resolved)
    frozen_grains: int = 0  # most grains held still at once by drop.freeze_beyond (0 when off)
    peak_overlap: float = float("nan")  # deepest contact overlap seen at the failure checks [m]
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
        d, g = self.config.projectile.diameter, self.config.bed.gravity
        return {
            "status": self.status,
            "partial": self.status.startswith("failed"),
            **s.to_dict(),
            "dimensionless": s.dimensionless(),
            "units": {**SUMMARY_UNITS, "trajectory": UNITS, "peak_overlap": "m"},
            "projectile_mass": self.trajectory.mass,
            "scales": {"D_b": d, "T_c": math.sqrt(d / g), "V_c": math.sqrt(g * d), "g": g},
            "drive": ({"drive": "constant_speed", "speed": self.config.drop.drive_speed,
                       "depth": self.config.drop.drive_depth, "units": {"speed": "m/s", "depth": "m"}}
                      if self.config.drop.drive == "constant_speed" else {"drive": "free"}),
            "seed": self.config.bed.seed,
            "config": self.config.to_dict(),
            "bed": self.bed_stats,
            "versions": self.versions,
            "wall_time": self.wall_time,
            "steps": self.steps,
            "iterations": self.iterations,
            "frozen_grains": self.frozen_grains,
            "peak_overlap": self.peak_overlap,
            "peak_overlap/d": self.peak_overlap / self.config.bed.grain_diameter,  # in mean grain diameters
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
                          diameter=cfg.projectile.diameter, height=cfg.drop.impact_height(cfg.bed.gravity),
                          rest_speed=cfg.drop.rest_speed, smoothing_time=cfg.drop.smoothing_time,
                          status=meta["status"], gravity=cfg.bed.gravity,
                          angle=columns.get("angle"), omega=columns.get("omega"), f_x=columns.get("f_x"),
                          torque=columns.get("torque"))
        return cls(config=cfg, trajectory=traj, bed_stats=meta.get("bed", {}),
                   wall_time=meta.get("wall_time") or float("nan"), steps=meta.get("steps", 0),
                   iterations=meta.get("iterations", 0), frozen_grains=meta.get("frozen_grains", 0),
                   peak_overlap=meta.get("peak_overlap", float("nan")), versions=meta.get("versions", {}))


STORE_TABLE = "runs.csv"
"""A sweep store's listing of its drops (bed2d.execution.sweep): its ``key`` column names run folders."""
STORE_RUNS = "runs"
"""The folder of a sweep store that holds one run folder per key."""


def store_listing(store: Path) -> set[str] | None:
    """The run keys a sweep store lists in its runs.csv, or None where ``store`` is not a sweep store."""
    table = store / STORE_TABLE
    if not (table.is_file() and (store / STORE_RUNS).is_dir()):
        return None
    with open(table, newline="") as fh:
        rows = csv.DictReader(fh)
        if "key" not in (rows.fieldnames or []):
            return None
        return {row["key"] for row in rows}


def run_folders(folder: str | Path) -> list[Path]:
    """The run folders below ``folder`` (any folder holding a run.json), in path order.

    Inside a sweep store only the runs its runs.csv lists count: a store keeps the folders of
    configurations it no longer runs (an earlier spec, a setting run again deeper), and those are
    another experiment.
    """
    folder = Path(folder)
    paths = sorted(p.parent for p in folder.rglob(RUN_FILE))
    stores = {t.parent: store_listing(t.parent) for t in [*folder.rglob(STORE_TABLE), folder / STORE_TABLE]}
    for store, keys in stores.items():
        if keys is not None:
            inside = store / STORE_RUNS
            paths = [p for p in paths if p.parent != inside or p.name in keys]
    return paths


def load_runs(folder: str | Path) -> list[Run]:
    """Every run below ``folder`` (:func:`run_folders`: a sweep store's listed runs only), in path order."""
    paths = run_folders(folder)
    if not paths:
        raise FileNotFoundError(f"{folder}: no {RUN_FILE} found below it")
    return [Run.load(p) for p in paths]
