"""LAMMPS's soft-sphere DEM on a bed2d bed: the contact law, the input scripts, the runs and their records.

Everything LAMMPS-specific of experiments/studies/dem/run.py. LAMMPS comes from the ``lammps`` pip
package (``pip install -e '.[dem]'``) and runs as its own executable; bed2d never imports this.

The soft model is ``pair_style granular``: a Hookean normal spring with damping set by a restitution
(LAMMPS refuses bed2d's 0), a tangential history spring (kt = 2/7 kn) capped by Coulomb friction, no
rolling resistance; floor and side walls are ``fix wall/gran`` with the same law. The coefficients are
bed2d's configured ones per pair (bed2d's mixing makes grain-grain, grain-wall and grain-projectile
exact). Disks are 2D (``fix enforce2d``, ``nve/sphere disc``) with bed2d's areal densities. kn gives a
largest overlap of ``overlap`` mean grain diameters to a mean grain hit at ``overlap_speed``; the time
step is 1/30 of the contact time of the two smallest grains, rounded so that bed2d's record interval
(solver.dt x drop.record_stride) is a whole number of DEM steps.

A drop is recorded as bed2d records one: z of the projectile's bottom above the first-contact height
of the settled bed (bed2d's own rule, on the DEM's grains), v, a = dv/dt over a record interval.
When it touches (t = 0) and when it has come to rest are bed2d's :class:`bed2d.sim.drop.RestTest`:
LAMMPS stops by that test, checked every REST_CHECK (a whole number of records), or at
drop.max_time; the record's t = 0 and status come from the same test replayed on the record.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from importlib import metadata
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.optimize import linprog
from scipy.spatial import cKDTree

import bed2d
from bed2d.execution.sweep import height_for_speed
from bed2d.sim.source import drop_versions
from bed2d.progress import Progress
from bed2d.record import Run, Trajectory, atomic_write
from bed2d.sim.bed import Bed, poured_grains, with_stats
from bed2d.sim.drop import RestTest, impact_setup
from bed2d.sim.packing import resolve_packing
from bed2d.sim.source import source_digest
from bed2d.sim.projectile import projectile_mass
from bed2d.spec import BedSpec, Config, ConfigError

ENGINE = "lammps"
BOX2D = "box2d"
"""bed2d on Box2D (solver.engine = 'box2d') dropping into bed2d's pymunk beds: the third engine of the table."""
KT_OVER_KN = 2 / 7
"""kt / kn of the tangential spring (the usual choice for spheres, kept for disks)."""
STEPS_PER_CONTACT = 30
"""DEM steps per contact time of the two smallest grains (at most: the step is rounded down to fit a record)."""
SETTLE_CHECK = 1e-3
"""Simulated time [s] between the DEM's checks of the fastest grain while it settles (and the least it settles)."""
POUR_FRICTION_TIME = 0.02
"""Simulated time [s] a bed poured at a lower friction settles at it in the DEM before the bed's friction is
restored (the default's copy settles in 12-17 ms): long enough for the shrunk grains to close their gaps
at the pour friction; a frictionless bed does not settle by the criterion (rattlers keep 0.015-0.025 m/s)."""
REST_CHECK = 5e-4
"""Simulated time [s] between the DEM's checks of the projectile's speed during the drop (about: rounded
to a whole number of records)."""
DEM_SOURCE = source_digest(("soft_sphere.py",), Path(__file__).resolve().parent)
"""Digest of this module, which writes the DEM's scripts and reads its records: in the DEM folders' key."""


@dataclass(frozen=True)
class SoftModel:
    """The DEM's contact law and time step, from a bed2d configuration (SI units)."""

    kn: float            # normal stiffness [N/m]
    kt: float            # tangential stiffness [N/m]
    restitution: float   # normal coefficient of restitution
    dt: float            # DEM time step [s]
    record_every: int    # DEM steps per bed2d record interval

    @classmethod
    def for_config(cls, cfg: Config, overlap: float, overlap_speed: float, stiffness: float,
                   restitution: float, tangential: float = KT_OVER_KN) -> "SoftModel":
        bed = cfg.bed
        areal = bed.grain_density * bed.thickness
        mean_mass = areal * math.pi * bed.grain_diameter ** 2 / 4
        kn = stiffness * mean_mass * overlap_speed ** 2 / (overlap * bed.grain_diameter) ** 2
        small = areal * math.pi * bed.min_grain_diameter ** 2 / 4
        contact_time = math.pi * math.sqrt(small / 2 / kn)
        record = cfg.solver.dt * cfg.drop.record_stride
        every = max(1, math.ceil(record / (contact_time / STEPS_PER_CONTACT)))
        return cls(kn=kn, kt=tangential * kn, restitution=restitution, dt=record / every, record_every=every)


def lammps_binary(projectile=None) -> tuple[list[str], dict]:
    """The command that runs LAMMPS's executable and its environment, or a one-line error (also for a
    ``projectile`` other than the freely turning disk that this DEM drops)."""
    if projectile is not None and (projectile.shape, projectile.rotation) != ("disk", "free"):
        raise ConfigError(f"projectile.shape = {projectile.shape!r}, projectile.rotation = {projectile.rotation!r}: "
                          "the DEM drops a freely turning disk only")
    try:
        import lammps  # noqa: F401 -- only to find the package
    except ImportError:
        raise ConfigError("lammps: not installed (pip install -e '.[dem]')") from None
    lmp = Path(lammps.__file__).parent / "lmp"
    venv_lib = Path(sys.prefix) / "lib"
    env = {**os.environ, "LD_LIBRARY_PATH": f"{venv_lib}:{os.environ.get('LD_LIBRARY_PATH', '')}",
           "OMP_NUM_THREADS": "1"}
    if not lmp.exists():
        raise ConfigError(f"lammps: no executable at {lmp}")
    return [str(lmp)], env


def run_lammps(script: str, folder: Path, ranks: int, log_name: str) -> float:
    """Run one LAMMPS input in ``folder``; returns the wall time [s]. A failure is one line with the log's error."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{log_name}.in").write_text(script)
    cmd, env = lammps_binary()
    if ranks > 1:
        cmd = [str(Path(sys.prefix) / "bin" / "mpirun"), "-np", str(ranks), *cmd]
    start = time.perf_counter()
    proc = subprocess.run([*cmd, "-in", f"{log_name}.in", "-log", f"{log_name}.log", "-screen", "none"],
                          cwd=folder, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        log = (folder / f"{log_name}.log").read_text() if (folder / f"{log_name}.log").exists() else ""
        errors = [ln for ln in (log + proc.stderr + proc.stdout).splitlines() if "ERROR" in ln]
        raise RuntimeError(f"LAMMPS failed in {folder}: {errors[-1] if errors else proc.stderr.strip()[-300:]}")
    return wall


def box_height(cfg: Config) -> float:
    """Height [m] of the DEM's box: the bed, the projectile above it and room to spare."""
    return 1.5 * cfg.bed.fill_depth + 2 * cfg.projectile.diameter + 0.1 * cfg.bed.width


def contact_law(model: SoftModel, friction: float) -> str:
    return (f"hooke {model.kn:.10g} {model.restitution:g} tangential linear_history {model.kt:.10g} 1.0 "
            f"{friction:g} damping coeff_restitution")


def pair_coefficients(cfg: Config, model: SoftModel, bed: BedSpec) -> str:
    proj = cfg.projectile
    return (f"pair_coeff 1 1 {contact_law(model, bed.friction)}\n"
            f"pair_coeff 1 2 {contact_law(model, proj.friction)}\n"
            f"pair_coeff 2 2 {contact_law(model, proj.friction)}\n")


def walls(bed: BedSpec, model: SoftModel) -> str:
    """Floor and side walls. Defined once with these IDs: a wall fix made anew forgets its contacts'
    tangential springs (a read_restart restores them into a fix of the same ID)."""
    wall = contact_law(model, bed.wall_friction)
    return (f"fix walls all wall/gran granular {wall} xplane 0.0 {bed.width:.10g}\n"
            f"fix floor all wall/gran granular {wall} yplane 0.0 NULL\n")


def common_setup(cfg: Config, model: SoftModel, mover: str, bed: BedSpec | None = None) -> str:
    """Pair style, neighbours, walls, gravity and integration: issued before settling and again after
    read_restart (LAMMPS restores a granular pair style with a zero cutoff otherwise). The grains' and
    walls' frictions are ``bed``'s (default: cfg's)."""
    bed = bed or cfg.bed
    skin = 0.2 * cfg.bed.min_grain_diameter
    return f"""
pair_style granular
{pair_coefficients(cfg, model, bed)}{walls(bed, model)}neighbor {skin:.6g} multi
comm_modify mode multi vel yes
neigh_modify delay 0
fix gravity all gravity {cfg.bed.gravity:.10g} vector 0 -1 0
fix move {mover} nve/sphere disc
fix flat all enforce2d
timestep {model.dt:.10g}
"""


def touching_radii(bed: Bed) -> np.ndarray:
    """The bed's radii [m], each made smaller by the least (in total area) that leaves no overlap.

    bed2d's rigid contacts rest at overlaps of up to the collision slop (the median is 0.03 % of a
    diameter, the largest 1 %): springs that stiff would release that as a jump of the whole bed.
    Shrinking is a linear programme: r_i - s_i, with s_i + s_j >= overlap_ij for every pair and
    s_i >= the overlap with a wall, minimizing sum r_i s_i. Every contact is kept, at zero overlap.
    """
    r, p, width = bed.radius, bed.position, bed.spec.width
    pairs = cKDTree(p).query_pairs(2 * r.max(), output_type="ndarray")
    i, j = pairs.T
    overlap = r[i] + r[j] - np.hypot(*(p[i] - p[j]).T)
    touch = overlap > 0
    i, j, overlap = i[touch], j[touch], overlap[touch]
    wall = np.concatenate([r - p[:, 0], r - (width - p[:, 0]), r - p[:, 1]])
    grain = np.tile(np.arange(len(r)), 3)
    on_wall = wall > 0
    n_pairs, n_walls = len(overlap), int(on_wall.sum())
    rows = np.concatenate([np.arange(n_pairs), np.arange(n_pairs), n_pairs + np.arange(n_walls)])
    cols = np.concatenate([i, j, grain[on_wall]])
    a = sparse.csr_matrix((-np.ones(len(rows)), (rows, cols)), shape=(n_pairs + n_walls, len(r)))
    res = linprog(c=r, A_ub=a, b_ub=-np.concatenate([overlap, wall[on_wall]]), bounds=(0, None), method="highs")
    if res.status != 0:
        raise RuntimeError(f"shrinking the bed's grains to touch failed: {res.message}")
    return r - res.x


def write_bed_data(path: Path, bed: Bed, cfg: Config) -> dict:
    """The bed2d bed as a LAMMPS data file (atom_style sphere: id type diameter density x y z), its grains
    made to touch without overlap (:func:`touching_radii`); returns what that changed."""
    radius = touching_radii(bed)
    rows = [f"{i + 1} 1 {2 * r:.12g} 1.0 {x:.12g} {y:.12g} 0.0"
            for i, (r, (x, y)) in enumerate(zip(radius, bed.position))]
    half = cfg.bed.grain_diameter
    text = (f"bed2d bed, seed {cfg.bed.seed}\n\n{bed.n_grains} atoms\n2 atom types\n\n"
            f"0.0 {cfg.bed.width:.12g} xlo xhi\n0.0 {box_height(cfg):.12g} ylo yhi\n{-half:g} {half:g} zlo zhi\n\n"
            "Atoms # sphere\n\n" + "\n".join(rows) + "\n")
    path.write_text(text)
    shrink = bed.radius - radius
    return {"area_change": float((radius ** 2).sum() / (bed.radius ** 2).sum() - 1),
            "largest_shrink": float(shrink.max() / (2 * bed.radius[shrink.argmax()])),
            "median_shrink": float(np.median(shrink / (2 * bed.radius)))}


def settle_script(cfg: Config, model: SoftModel, ranks: int, fall_time: float = 0.0) -> str:
    """Settle the bed of bed.data under the DEM's contacts until the fastest grain is slower than settle_speed,
    testing from ``fall_time`` on (a pour: when its top row could have landed, as bed2d does). A bed poured
    at a lower friction (bed.pour_friction) first settles at it for POUR_FRICTION_TIME, as bed2d settled it;
    settled at the bed's friction from the start, a frictionless bed's copy lost its contact network
    (4.06 to 3.64 contacts a grain). One poured above it bed2d settled again at the bed's friction: so does
    its copy."""
    bed = cfg.bed
    prep = bed if bed.settled_again else bed.preparation_spec
    at_pour = (f"run {max(1, round(POUR_FRICTION_TIME / model.dt))}\n"
               f"{pair_coefficients(cfg, model, bed)}{walls(bed, model)}") if prep != bed else ""
    areal = bed.grain_density * bed.thickness
    check = max(1, round(SETTLE_CHECK / model.dt))
    first = max(check, round(fall_time / model.dt))
    most = math.ceil(bed.max_settle_time / model.dt)
    return f"""units si
dimension 2
atom_style sphere
boundary f fm p
atom_modify map array
newton off
{"processors * 1 1" if ranks > 1 else ""}
# the box's top follows a grain that splashes above it (with f, LAMMPS would lose it); the restart keeps this
read_data bed.data
set type 1 density/disc {areal:.10g}
# the projectile waits, held still, at the top of the box (LAMMPS cannot add atoms after read_restart)
create_atoms 2 single {cfg.bed.width / 2:.12g} {box_height(cfg) - cfg.projectile.diameter:.12g} 0.0
set type 2 diameter {cfg.projectile.diameter:.10g}
set type 2 density/disc {areal * cfg.projectile.density / bed.grain_density:.10g}
group grains type 1
{common_setup(cfg, model, "grains", prep)}
variable speed atom sqrt(vx*vx+vy*vy)
compute vmax all reduce max v_speed
thermo_style custom step time c_vmax
thermo {check}
run {first}
{at_pour}label settle
run {check}
if "$(c_vmax) > {bed.settle_speed:g} && $(step) < {most}" then "jump SELF settle"
print "SETTLED $(step) $(time:%.10g) $(c_vmax:%.6g)"
write_dump all custom settled.dump id type radius x y vx vy omegaz modify format float %.12g
write_restart settled.restart
"""


def records_per_check(model: SoftModel) -> int:
    """Records between two of the DEM's rest checks (REST_CHECK, rounded to whole records)."""
    return max(1, round(REST_CHECK / (model.record_every * model.dt)))


def drop_script(cfg: Config, model: SoftModel, ranks: int, start: tuple[float, float], speed: float,
                n_grains: int, surface: float) -> str:
    """Read the settled bed, add the projectile at ``start`` moving down at ``speed``; record every record
    interval; stop by bed2d's rest test (touched once z < 0, i.e. its bottom below ``surface``), or at max_time."""
    proj, drop = cfg.projectile, cfg.drop
    chunk = model.record_every * records_per_check(model)
    rest_chunks = RestTest.for_drop(drop, chunk * model.dt).needed
    most = math.ceil(drop.max_time / model.dt)
    pid = n_grains + 1
    x0, y0 = start
    return f"""units si
dimension 2
atom_style sphere
boundary f f p
atom_modify map array
newton off
{"processors * 1 1" if ranks > 1 else ""}
read_restart settled.restart
group projectile id {pid}
set group projectile x {x0:.12g} y {y0:.12g}
velocity projectile set 0.0 {-speed:.12g} 0.0
{common_setup(cfg, model, "all")}
reset_timestep 0
variable t equal time
variable py equal y[{pid}]
variable pvx equal vx[{pid}]
variable pvy equal vy[{pid}]
variable pfy equal fy[{pid}]
variable pspeed equal sqrt(vx[{pid}]^2+vy[{pid}]^2)
fix record all print {model.record_every} "${{t}} ${{py}} ${{pvx}} ${{pvy}} ${{pfy}}" file trajectory.txt screen no title "t y vx vy fy"
thermo_style custom step time v_py v_pvy
thermo {chunk}
variable touched equal 0
variable rested equal 0
label drop
run {chunk} pre no post no
if "${{py}} < {surface + proj.diameter / 2:.15g}" then "variable touched equal 1"
if "${{touched}} == 1 && ${{pspeed}} < {drop.rest_speed:g}" then "variable rested equal $(v_rested+1)" else "variable rested equal 0"
if "${{rested}} < {rest_chunks} && $(step) < {most}" then "jump SELF drop"
print "DONE $(step) ${{rested}}"
"""


def dem_bed(cfg: Config, folder: Path) -> Bed:
    """The DEM's settled bed as a bed2d Bed (for its surface, statistics and the impact setup)."""
    lines = (folder / "settled.dump").read_text().splitlines()
    start = lines.index(next(ln for ln in lines if ln.startswith("ITEM: ATOMS"))) + 1
    data = np.loadtxt(lines[start:], ndmin=2)
    data = data[np.argsort(data[:, 0])]
    data = data[data[:, 1] == 1]  # the grains; the projectile waits at the top
    meta = json.loads((folder / "settle.json").read_text())
    n = len(data)
    bed = Bed(spec=cfg.bed, solver=cfg.solver, radius=data[:, 2], position=data[:, 3:5], angle=np.zeros(n),
              velocity=data[:, 5:7], angular_velocity=data[:, 7], settle_time=meta["settle_time"],
              settle_wall_time=meta["wall_time"], settled=meta["settled"])
    return with_stats(bed)


def poured_bed(cfg: Config) -> tuple[Bed, float]:
    """bed2d's pour before it settles (bed2d.sim.bed.poured_grains): the same grains on the same loose
    grid, at rest; and the time its top row takes to fall to the floor [s]."""
    diameters, position, fall_time = poured_grains(cfg.bed)
    n = len(diameters)
    bed = Bed(spec=cfg.bed, solver=cfg.solver, radius=diameters / 2, position=position, angle=np.zeros(n),
              velocity=np.zeros((n, 2)), angular_velocity=np.zeros(n), settle_time=0.0, settle_wall_time=0.0,
              settled=False)
    return bed, fall_time


PREPARATIONS = ("bed2d", "pour")
"""How the DEM gets its bed: bed2d's settled bed, settled again (the default); or bed2d's pour of the same
grains from the same grid, settled by the DEM alone."""


def settle_dem(cfg: Config, model: SoftModel, folder: Path, ranks: int, preparation: str = "bed2d") -> Bed:
    """The DEM's bed for cfg's seed, settled once and kept in ``folder``."""
    if not (folder / "settle.json").exists():
        folder.mkdir(parents=True, exist_ok=True)
        if preparation == "pour":
            bed, fall_time = poured_bed(cfg)
        else:
            bed, fall_time = bed2d.get_bed(cfg.bed, cfg.solver)[0], 0.0
        shrunk = write_bed_data(folder / "bed.data", bed, cfg)
        wall = run_lammps(settle_script(cfg, model, ranks, fall_time), folder, ranks, "settle")
        line = next(ln for ln in (folder / "settle.log").read_text().splitlines() if ln.startswith("SETTLED"))
        _, step, t, vmax = line.split()
        meta = {"settle_time": float(t), "max_grain_speed": float(vmax), "wall_time": wall,
                "settled": float(vmax) <= cfg.bed.settle_speed, "kn": model.kn, "dt": model.dt, "ranks": ranks,
                "preparation": preparation, "radii_made_to_touch": shrunk}
        with atomic_write(folder / "settle.json") as fh:
            fh.write(json.dumps(meta, indent=2) + "\n")
    return dem_bed(cfg, folder)


def dem_record(cfg: Config, folder: Path, surface: float, speed0: float) -> tuple[Trajectory, np.ndarray]:
    """The DEM record as a bed2d Trajectory (z of the projectile's bottom above the surface, t = 0 at
    contact by bed2d's rest test; row 0 is the release, not a check) and the projectile's speed [m/s]."""
    data = np.loadtxt(folder / "trajectory.txt", skiprows=1, ndmin=2)
    t, y, vx, v, fy = data.T
    radius = cfg.projectile.diameter / 2
    mass = projectile_mass(cfg.bed, cfg.projectile)
    z = y - radius - surface
    speed = np.hypot(vx, v)
    step = t[1] - t[0]
    a = np.diff(np.concatenate([[-speed0], v])) / step
    rest = RestTest.for_drop(cfg.drop, step)
    for zi, si in zip(z[1:], speed[1:]):
        rest.update(zi, si)
        if rest.contact is not None:
            break
    traj = Trajectory(t=t - rest.contact_time(step), z=z, v=v, a=a, f_contact=fy + mass * cfg.bed.gravity,
                      x=np.zeros_like(t), mass=mass, diameter=cfg.projectile.diameter, height=cfg.drop.height,
                      rest_speed=cfg.drop.rest_speed, smoothing_time=cfg.drop.smoothing_time, status="ok",
                      gravity=cfg.bed.gravity)
    return traj, speed


def came_to_rest(traj: Trajectory, speed: np.ndarray, cfg: Config, model: SoftModel) -> bool:
    """bed2d's rest test replayed on the record at the checks LAMMPS stopped by."""
    every = records_per_check(model)
    rest = RestTest.for_drop(cfg.drop, every * model.record_every * model.dt)
    return any(rest.update(traj.z[i], speed[i]) for i in range(every, len(traj.z), every))


def drop_dem(cfg: Config, model: SoftModel, bed_folder: Path, out: Path, ranks: int) -> Path:
    """One DEM drop on the bed settled in ``bed_folder``; the run is saved in ``out``."""
    bed = dem_bed(cfg, bed_folder)
    x0, surface, bottom0, speed0 = impact_setup(bed, cfg)
    work = out / "lammps"
    work.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(bed_folder / "settled.restart", work / "settled.restart")
    script = drop_script(cfg, model, ranks, (x0, bottom0 + cfg.projectile.diameter / 2), speed0, bed.n_grains,
                         surface)
    wall = run_lammps(script, work, ranks, "drop")
    traj, speed = dem_record(cfg, work, surface, speed0)
    done = next(ln for ln in (work / "drop.log").read_text().splitlines() if ln.startswith("DONE")).split()
    traj = replace(traj, status="ok" if came_to_rest(traj, speed, cfg, model) else "time_limit", a_smooth=None)
    stats = {**bed.stats, "engine": ENGINE, "kn": model.kn, "kt": model.kt, "restitution": model.restitution,
             "dem_dt": model.dt, "ranks": ranks}
    (work / "settled.restart").unlink()
    Run(config=cfg, trajectory=traj, bed_stats=stats, wall_time=wall, steps=int(done[1])).save(out)
    return out


def box2d_config(cfg: Config) -> Config:
    """cfg's drops on Box2D, into the beds pymunk settles for cfg."""
    return cfg.replace(solver={"engine": "box2d", "bed_engine": cfg.solver.settle_engine})


def drop_bed2d(cfg: Config, out: Path) -> Path:
    bed, _ = bed2d.get_bed(cfg.bed, cfg.solver)
    run = bed2d.drop(bed, cfg)
    run.bed_stats.update(engine=f"bed2d ({cfg.solver.engine})")
    return run.save(out)


def speed_label(speed: float) -> str:
    return f"speed-{speed:g}"


def height_for(speed: float, cfg: Config) -> float:
    """Free-fall height [m] that gives an impact speed of ``speed`` sqrt(g D_b)."""
    return height_for_speed(speed * math.sqrt(cfg.bed.gravity * cfg.projectile.diameter), cfg.bed.gravity)


def setup_key(base: Config, **model) -> str:
    """Hash of everything a folder's runs depend on: the whole base configuration (--config, --set,
    --quick), bed2d's physics versions and simulator source, and for the DEM its soft model, preparation,
    ranks, LAMMPS version and this module's digest. Folders are named by it, so a changed setting is computed anew and never
    reads another's runs."""
    ident = {"config": base.to_dict(), "versions": drop_versions(base.solver), **model}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:12]


def bed2d_folder(base: Config) -> str:
    """Where bed2d's runs of ``base`` go: ``bed2d-<setup key>``."""
    return f"bed2d-{setup_key(base)}"


def dem_folder(base: Config, model: SoftModel, label: str, preparation: str, ranks: int) -> str:
    """Where the DEM's runs and beds go: ``<label>-<setup key>`` (label: :func:`engine_folder`)."""
    try:
        lammps_version = metadata.version("lammps")
    except metadata.PackageNotFoundError:
        lammps_version = "not installed"
    return f"{label}-{setup_key(base, model=asdict(model), preparation=preparation, ranks=ranks, lammps=lammps_version, script=DEM_SOURCE)}"


def folder_label(name: str) -> str | None:
    """The engine label of a run folder named by :func:`bed2d_folder` or :func:`dem_folder` (None otherwise)."""
    label, dash, key = name.rpartition("-")
    if not dash or len(key) != 12 or not (label in ("bed2d", BOX2D) or label.startswith(ENGINE)):
        return None
    return label


def task(kind: str, cfg: Config, model: SoftModel | None, bed_folder: Path | None, out: Path, ranks: int) -> str:
    """One drop (run in a worker process); returns a line for the log."""
    start = time.perf_counter()
    if kind in ("bed2d", BOX2D):
        drop_bed2d(cfg, out)
    else:
        drop_dem(cfg, model, bed_folder, out, ranks)
    return f"{kind} seed {cfg.bed.seed} h={cfg.drop.height:.4g} m: {time.perf_counter() - start:.0f} s"


DEFAULT_MODEL = {"stiffness": 1.0, "kt": KT_OVER_KN, "restitution": 0.1}
"""The soft model's defaults: kn times the overlap rule's, kt / kn, the normal restitution."""


def engine_folder(preparation: str = "bed2d", ranks: int = 1, **model) -> str:
    """The DEM's label in the tables: ``lammps``, or e.g. ``lammps_stiffness_4`` (``lammps_pour``,
    ``lammps_ranks_2``) for a model (a preparation, a rank count) off the defaults."""
    changed = [f"{k}_{v:g}" for k, v in model.items() if not math.isclose(v, DEFAULT_MODEL[k])]
    return "_".join([ENGINE, *changed, *([preparation] if preparation != "bed2d" else []),
                     *([f"ranks_{ranks}"] if ranks != 1 else [])])


def bed_task(cfg: Config, model: SoftModel, folder: Path, ranks: int, preparation: str) -> str:
    bed = settle_dem(cfg, model, folder, ranks, preparation)
    return (f"DEM bed seed {cfg.bed.seed}: {bed.n_grains} grains, settled in {bed.settle_time * 1e3:.0f} ms "
            f"(fastest grain {bed.stats['max_grain_speed']:.2g} m/s)")


def seed_configs(base: Config, seeds, preparation: str = "bed2d") -> dict[int, Config]:
    """Each bed realization's configuration, a bed.packing_fraction target resolved to the pour fields
    that reach it (bed2d's search, bed2d.sim.packing): the DEM settles bed2d's bed of those fields."""
    if base.bed.packing_fraction != "none" and preparation != "bed2d":
        raise ConfigError(f"bed.packing_fraction = {base.bed.packing_fraction!r}: bed2d's pour reaches it, so "
                          f"the DEM must settle bed2d's beds (--preparation bed2d, not {preparation})")
    return {seed: resolve_packing(base.replace(bed={"seed": seed}), progress=Progress()) for seed in seeds}


def run_crosscheck(base: Config, model: SoftModel, beds: dict[int, Config], speeds, engines, out: Path, dem: str,
                   jobs: int, ranks: int, preparation: str = "bed2d") -> list[str]:
    """Every drop of the beds (:func:`seed_configs`) x speeds in each engine that ``out`` does not hold yet;
    returns the failures.

    Runs go to folders named by their setup (:func:`bed2d_folder`, :func:`dem_folder`): another
    configuration or soft model into the same ``out`` is computed in folders of its own. The DEM beds
    are settled first (one per seed, in parallel), then the drops run, each saved as it ends.
    """
    folders = {"bed2d": bed2d_folder(base), ENGINE: dem_folder(base, model, dem, preparation, ranks),
               BOX2D: f"{BOX2D}-{setup_key(box2d_config(base))}"}
    todo = []
    for seed, seeded in beds.items():
        for speed in speeds:
            cfg = seeded.replace(drop={"height": height_for(speed, base)})
            for engine in engines:
                folder = out / folders[engine] / f"seed-{seed}" / speed_label(speed)
                if not (folder / "run.json").exists():
                    todo.append((engine, box2d_config(cfg) if engine == BOX2D else cfg, model,
                                 out / folders[ENGINE] / f"seed-{seed}" / "bed", folder, ranks))
    failures = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for seed in sorted({job[1].bed.seed for job in todo}):
            bed2d.get_bed(beds[seed].bed, base.solver)  # settled once, then cached
        dem_beds = {job[1].bed.seed: job for job in todo if job[0] == ENGINE}
        waits = [pool.submit(bed_task, job[1], model, job[3], ranks, preparation)
                 for job in dem_beds.values()]
        for f in waits:
            print(f.result(), flush=True)
        print(f"{len(todo)} drops to run", flush=True)
        futures = {pool.submit(task, *job): job for job in todo}
        for f in as_completed(futures):
            try:
                print(f.result(), flush=True)
            except (RuntimeError, OSError, ValueError) as exc:
                engine, cfg = futures[f][:2]
                failures.append(f"{engine} seed {cfg.bed.seed} h={cfg.drop.height:.4g} m: {exc}")
                print(f"failed: {failures[-1]}", flush=True)
    return failures


