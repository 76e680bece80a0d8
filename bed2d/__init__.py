"""bed2d: a 2D granular bed for impact experiments, and the Katsuragi-Durian force-law analysis.

The pipeline, one subpackage a stage: :mod:`bed2d.sim` (pymunk: bed, drop), :mod:`bed2d.record`
(trajectories and runs on disk), :mod:`bed2d.analysis` (the force law, no pymunk), :mod:`bed2d.output`
(figures, GIF, reports), :mod:`bed2d.execution` (sweeps, pipelines); :mod:`bed2d.cli` parses.

>>> import bed2d
>>> cfg = bed2d.Config()
>>> cfg.replace(drop={"height": 0.2}).drop.height
0.2
"""

from importlib import metadata

from .spec import BedSpec, Config, ConfigError, DropSpec, ProjectileSpec, SolverSpec

from .spec_toml import load_config

__version__ = metadata.version("bed2d")  # the one place it is set is pyproject.toml

__all__ = ["BedSpec", "Config", "ConfigError", "DropSpec", "ProjectileSpec", "SolverSpec", "load_config",
           "build_bed", "drop", "Run", "Trajectory", "get_bed", "__version__"]


def __getattr__(name):
    # The simulator (pymunk) loads only when asked for, so `bed2d.analysis` works without it.
    if name == "build_bed":
        from .sim.bed import build_bed
        return build_bed
    if name == "get_bed":
        from .sim.cache import get_bed
        return get_bed
    if name == "drop":
        from .sim.drop import drop
        return drop
    if name == "Run":
        from .record import Run
        return Run
    if name == "Trajectory":
        from .record import Trajectory
        return Trajectory
    raise AttributeError(f"module 'bed2d' has no attribute {name!r}")
