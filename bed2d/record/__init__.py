"""Recorded data, no pymunk: the trajectory of a drop, a run on disk, animation frames, file helpers."""

from .io import atomic_write, nan_to_none, read_columns
from .run import RUN_FILE, STORE_RUNS, STORE_TABLE, TRAJECTORY_FILE, Run, load_runs, run_folders, versions
from .trajectory import COLUMNS, DropSummary, Trajectory

__all__ = ["COLUMNS", "DropSummary", "RUN_FILE", "Run", "TRAJECTORY_FILE", "Trajectory", "atomic_write",
           "load_runs", "nan_to_none", "read_columns", "run_folders", "STORE_RUNS", "STORE_TABLE", "versions"]
