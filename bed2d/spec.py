"""Specifications of a bed, a projectile, a drop and the solver.

Every spec is a small frozen dataclass in SI units. Each field's metadata holds
its unit and the rule it must obey; rules are checked when the spec is made,
so a bad value fails at once with a one-line :class:`ConfigError` that names
the field, the value and the rule.

>>> from bed2d.spec_toml import with_overrides
>>> cfg = Config()
>>> with_overrides(cfg, ["projectile.diameter=0.02"]).projectile.diameter
0.02
>>> with_overrides(cfg, ["bed.friction=-1"])
Traceback (most recent call last):
...
bed2d.spec.ConfigError: bed.friction = -1.0: must be in [0, 2]
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field, fields
from typing import Any

from .shapes import SHAPES, unread_shape_field
from .spec_fields import (AUTO, ConfigError, _fraction, _non_negative, _positive, _rule, _Spec, _spec_field,
                          commented_toml, did_you_mean)
from .solver_rules import (MAX_STEP_TRAVEL, MIN_DROP_ITERATIONS, TOP_SPEED, drop_iterations_rule,  # noqa: F401
                           grain_layers, rule_dt)

G = 9.81
"""Earth's gravitational acceleration [m/s^2]: the default of bed.gravity."""

# pymunk's collision_bias is exp(-1/tau); below this tau it underflows to 0.
MIN_OVERLAP_RELAXATION_TIME = 1.0 / 700.0

PREPARATIONS = ("pour", "tap")
TAP_FIELDS = ("taps", "tap_amplitude", "tap_frequency")
"""Bed fields only the 'tap' preparation reads: left at their defaults otherwise."""


@dataclass(frozen=True)
class BedSpec(_Spec):
    """A box (floor and two side walls) filled with frictional disks poured under gravity.

    Friction mixing: pymunk multiplies the ``friction`` of the two shapes in a
    contact. bed2d gives grains sqrt(friction), walls wall_friction/sqrt(friction)
    and the projectile projectile.friction/sqrt(friction), so grain-grain,
    grain-wall and grain-projectile contacts act with exactly the configured
    coefficients. (Projectile-wall contacts then get
    projectile.friction * wall_friction / friction.) Restitution is mixed the
    same way, with one coefficient for every contact.
    """

    SECTION = "bed"
    grain_diameter: float = _spec_field(0.002, _positive("m", "mean grain diameter"))
    size_distribution: str = _spec_field("uniform", _rule(
        "", "must be 'uniform' or 'bidisperse'", lambda s: s in ("uniform", "bidisperse"),
        "'uniform': diameters uniform in grain_diameter*(1 +- polydispersity); "
        "'bidisperse': two sizes with size_ratio and large_fraction", kind=str))
    polydispersity: float = _spec_field(0.2, _fraction("uniform: half-width of the diameter spread, relative"))
    size_ratio: float = _spec_field(1.4, _rule(
        "1", "must be >= 1", lambda x: x >= 1, "bidisperse: large/small diameter ratio"))
    large_fraction: float = _spec_field(0.5, _rule(
        "1", "must be in [0, 1]", lambda x: 0 <= x <= 1, "bidisperse: number fraction of large grains"))
    grain_density: float = _spec_field(2500.0, _positive("kg/m^3", "grain material density (glass: 2500)"))
    thickness: float = _spec_field(0.002, _positive(
        "m", "thickness of the 2D layer: mass = density * area * thickness, for grains and projectile"))
    friction: float = _spec_field(0.5, _rule(
        "1", "must be in [0, 2]", lambda x: 0 <= x <= 2, "friction coefficient between two grains"))
    wall_friction: float = _spec_field(0.5, _rule(
        "1", "must be in [0, 2]", lambda x: 0 <= x <= 2, "friction coefficient between grain and wall or floor"))
    restitution: float = _spec_field(0.0, _rule(
        "1", "must be in [0, 1]", lambda x: 0 <= x <= 1, "coefficient of restitution of every contact"))
    width: float = _spec_field(0.256, _positive("m", "inner width of the container"))
    fill_depth: float = _spec_field(0.072, _positive("m", "target height of the settled bed"))
    seed: int = _spec_field(1, _non_negative("", "seed of grain sizes and pouring (the bed realization)", int))
    gravity: float = _spec_field(G, _positive(
        "m/s^2", "gravitational acceleration: the bed settles and the projectile falls under it"))
    settle_speed: float = _spec_field(0.01, _positive(
        "m/s", "settling ends when the fastest grain is slower than this"))
    max_settle_time: float = _spec_field(3.0, _positive("s", "settling gives up after this simulated time"))
    preparation: str = _spec_field("pour", _rule(
        "", "must be 'pour' or 'tap'", lambda s: s in PREPARATIONS,
        "how the bed is made: 'pour' (the grains fall from a loose grid and settle) or 'tap' (that pour, "
        "then bed.taps taps of the box, each followed by settling again)", kind=str))
    pour_friction: float | str = _spec_field("same", {**_rule(
        "1", "must be in [0, 2]", lambda x: 0 <= x <= 2,
        "friction of every contact while the bed is made ('same': bed.friction and bed.wall_friction); "
        "lower packs denser; a bed made above the drop's friction is settled again at it before the drop, "
        "which always runs at bed.friction"), "auto": "same"})
    packing_fraction: float | str = _spec_field("none", {**_rule(
        "1", "must be in (0, 1)", lambda x: 0 < x < 1,
        "target area fraction under the impact point (+-3 D_b, 0.25-2.25 D_b deep), reached within "
        "bed.packing_tolerance by choosing each bed's pour ('none': what the preparation gives)"), "auto": "none"})
    packing_tolerance: float = _spec_field(0.002, _rule(
        "1", "must be in (0, 0.05]", lambda x: 0 < x <= 0.05,
        "how close to bed.packing_fraction each bed must come (a small bed's window is noisier)"))
    pour_drag: float = _spec_field(0.0, _non_negative(
        "1/s", "a viscous drag rate on every grain while it is poured (a slow deposition, as through a fluid: "
        "looser), removed, and the bed settled again, before the drop; the grains sink at gravity/pour_drag, "
        "at least 10 x settle_speed (0: none)"))
    taps: int = _spec_field(10, _positive("", "tap: number of taps", int))
    tap_amplitude: float = _spec_field(2.0, _positive(
        "g", "tap: peak acceleration of the box in a tap, in units of bed.gravity (above 1 the grains lift off)"))
    tap_frequency: float = _spec_field(30.0, _positive(
        "Hz", "tap: a tap is one cycle of a vertical sine of the box at this frequency"))

    def __post_init__(self):
        super().__post_init__()
        if self.packing_fraction != "none" and self.pour_friction == "same" and self.pour_drag > 0:
            raise ConfigError(f"bed.pour_drag = {self.pour_drag!r}: bed.packing_fraction chooses it (with "
                              "bed.pour_friction); leave it at 0")
        if self.packing_fraction != "none" and self.preparation != "pour":
            raise ConfigError(f"bed.packing_fraction = {self.packing_fraction!r}: reached by the pour friction, so "
                              f"bed.preparation must be 'pour' (it is {self.preparation!r})")
        if self.pour_drag > 0 and self.gravity / self.pour_drag < 10 * self.settle_speed:
            raise ConfigError(f"bed.pour_drag = {self.pour_drag!r}: the grains would sink at gravity/pour_drag = "
                              f"{self.gravity / self.pour_drag:.3g} m/s, below 10 x bed.settle_speed "
                              f"(at most {self.gravity / (10 * self.settle_speed):.4g} 1/s)")
        if self.preparation != "tap":
            for f in fields(self):
                if f.name in TAP_FIELDS and getattr(self, f.name) != f.default:
                    raise ConfigError(f"bed.{f.name} = {getattr(self, f.name)!r}: read by bed.preparation = "
                                      f"'tap' only (it is {self.preparation!r})")
        if self.width < 10 * self.grain_diameter:
            raise ConfigError(f"bed.width = {self.width!r}: must be at least 10 grain diameters")
        if self.fill_depth < 5 * self.grain_diameter:
            raise ConfigError(f"bed.fill_depth = {self.fill_depth!r}: must be at least 5 grain diameters")

    @property
    def preparation_spec(self) -> "BedSpec":
        """The spec the bed is made under: every contact at pour_friction ('same': this spec)."""
        if self.pour_friction == "same":
            return self
        return dataclasses.replace(self, friction=self.pour_friction, wall_friction=self.pour_friction,
                                   pour_friction="same", packing_fraction="none")

    @property
    def settled_again(self) -> bool:
        """Whether the bed is settled again at bed.friction after it is made: a pour above the drop's
        friction (grains' or walls') leaves a bed not at rest at it (experiments/studies/packing/resettle.py: poured
        at 0.66-2, it compacted by 0.002-0.019 under the impact point in 80-170 ms). One made at a lower
        friction is at rest at a higher one."""
        return self.pour_friction != "same" and self.pour_friction > min(self.friction, self.wall_friction)

    @property
    def min_grain_diameter(self) -> float:
        """Smallest diameter the size distribution can give [m]."""
        if self.size_distribution == "uniform":
            return self.grain_diameter * (1 - self.polydispersity)
        if self.large_fraction >= 1:
            return self.grain_diameter
        return self.grain_diameter / self.size_ratio if self.large_fraction > 0 else self.grain_diameter


@dataclass(frozen=True)
class ProjectileSpec(_Spec):
    """The heavy intruder dropped into the bed: a disk, or a polygon (:mod:`bed2d.shapes`)."""

    SECTION = "projectile"
    diameter: float = _spec_field(0.016, _positive(
        "m", "projectile diameter D_b; of another shape, its width W at projectile.angle = 0 (the length scale)"))
    density: float = _spec_field(7800.0, _positive("kg/m^3", "projectile density (steel: 7800)"))
    friction: float = _spec_field(0.5, _rule(
        "1", "must be in [0, 2]", lambda x: 0 <= x <= 2, "friction coefficient between projectile and grain"))
    x_offset: float = _spec_field(0.0, _rule(
        "m", "must be finite", lambda x: True, "impact point relative to the container's centre line"))
    shape: str = _spec_field("disk", _rule(
        "", f"must be one of {', '.join(SHAPES)}", lambda s: s in SHAPES, "'disk'; 'polygon' (regular, a vertex "
        "down); 'nose' (an isosceles triangle on a flat back, tip down); 'plate' (a rectangle, flat face down); "
        "'ellipse' (a polygon): each projectile.diameter wide", kind=str))
    sides: int = _spec_field(6, _rule("", "must be >= 3", lambda n: n >= 3, "polygon: number of sides", int))
    half_angle: float = _spec_field(30.0, _rule(
        "deg", "must be in (0, 90)", lambda a: 0 < a < 90, "nose: half-angle of its tip"))
    aspect: float = _spec_field(0.5, _rule(
        "1", "must be in (0, 10]", lambda a: 0 < a <= 10, "plate, ellipse: height over width"))
    vertices: int = _spec_field(48, _rule(
        "", "must be >= 8", lambda n: n >= 8, "ellipse: vertices of its polygon", int))
    angle: float = _spec_field(0.0, _rule(
        "deg", "must be in [-180, 180]", lambda a: -180 <= a <= 180, "orientation at release, counter-clockwise"))
    rotation: str = _spec_field("free", _rule(
        "", "must be 'free' or 'fixed'", lambda s: s in ("free", "fixed"),
        "'free': it turns as the grains push it; 'fixed': it keeps projectile.angle", kind=str))
    mass: str = _spec_field("disk", _rule(
        "", "must be 'disk' or 'area'", lambda s: s in ("disk", "area"), "'disk': a disk's of diameter W at "
        "projectile.density (shapes compare at equal m/W); 'area': density x area x bed.thickness", kind=str))

    def __post_init__(self):
        super().__post_init__()
        unread = unread_shape_field(self)
        if unread:
            raise ConfigError(unread)


ENGINES = ("pymunk", "box2d")
DRIVES = ("free", "constant_speed")
DRIVE_FIELDS = ("drive_speed", "drive_depth")
"""Drop fields read by a driven intrusion only."""

@dataclass(frozen=True)
class DropSpec(_Spec):
    """One drop and what is recorded of it.

    The free fall is not simulated: the projectile starts just above the local
    surface, moving down at the speed that the rest of the fall would give, so
    that it meets the surface at v0 = sqrt(2 g height).
    """

    SECTION = "drop"
    height: float = _spec_field(0.1, _non_negative("m", "free-fall height h above the surface"))
    rest_speed: float = _spec_field(0.02, _positive("m/s", "the projectile counts as at rest below this speed"))
    rest_time: float = _spec_field(0.02, _positive("s", "the drop ends once the projectile has rested this long"))
    max_time: float = _spec_field(0.6, _positive("s", "the drop ends at this time after release in any case"))
    record_stride: int = _spec_field(1, _positive("steps", "record every this many steps", int))
    smoothing_time: float = _spec_field(0.004, _positive("s", "window of the smoothed acceleration a_smooth"))
    freeze_beyond: float = _spec_field(0.0, _non_negative(
        "D_b", "speed lever, off at 0: grains slower than rest_speed and farther than this many projectile "
        "diameters plus the penetration depth from the projectile are held still (made kinematic); "
        "5 moves the default's final depths by under 2 % (benchmarks/bench.py --levers)"))
    drive: str = _spec_field("free", _rule(
        "", "must be 'free' or 'constant_speed'", lambda s: s in DRIVES,
        "'free': the projectile falls from height; 'constant_speed': it is driven down at drive_speed from "
        "just above the surface to drive_depth whatever the bed pushes (a kinematic body), and the run "
        "records the force it feels; drive_speed = sqrt(2 g h) holds a drop's impact speed", kind=str))
    drive_speed: float = _spec_field(0.1, _positive("m/s", "the driven intruder's constant speed, downward"))
    drive_depth: float = _spec_field(0.03, _positive(
        "m", "the depth of the driven intruder's lowest point below the surface at which the run ends"))

    def impact_height(self, gravity: float) -> float:
        """The free-fall height [m] of the speed at first contact: height, or drive_speed's when driven."""
        return self.drive_speed ** 2 / (2 * gravity) if self.drive == "constant_speed" else self.height


BOX2D_MAX_VERTICES = 8
PYMUNK_FIELDS = ("iterations", "settle_iterations", "collision_slop", "overlap_relaxation_time", "broadphase")
"""Solver fields only pymunk reads: left at their defaults when no phase runs on pymunk."""
BOX2D_FIELDS = ("substeps", "contact_hertz", "contact_damping_ratio", "contact_push_speed", "threads")
"""Solver fields only Box2D reads: left at their defaults when no phase runs on Box2D."""
BOX2D_HERTZ_CAP = 0.125
"""Box2D v3.1 on uses min(contact hertz, this x the sub-step rate): a stiffer setting would be ignored."""


@dataclass(frozen=True)
class SolverSpec(_Spec):
    """The rigid-body engine and its settings, scaled to the grain size rather than the engines' absolute
    defaults. pymunk (Chipmunk 2) solves contacts by sequential impulses with ``iterations``; Box2D v3
    (``pip install 'bed2d[box2d]'``) by a soft step: ``substeps`` per step, contacts as springs of
    ``contact_hertz`` with ``contact_damping_ratio``, overlaps pushed out at ``contact_push_speed``."""

    SECTION = "solver"
    engine: str = _spec_field("pymunk", _rule(
        "", "must be 'pymunk' or 'box2d'", lambda s: s in ENGINES,
        "the engine that runs the drop: pymunk (the reference) or box2d (the fast option, extra bed2d[box2d])",
        kind=str))
    bed_engine: str = _spec_field("same", _rule(
        "", "must be 'same', 'pymunk' or 'box2d'", lambda s: s in ("same", *ENGINES),
        "the engine that pours and settles the bed ('same': solver.engine); either engine drops into "
        "either's bed", kind=str))
    dt: float = _spec_field(1e-4, _positive("s", "time step"))
    iterations: int | str = _spec_field(AUTO, {**_positive(
        "", "solver iterations per step of the drop: 'auto' follows the bed's depth in grain layers "
        f"(5/3 a layer, at least {MIN_DROP_ITERATIONS}: 60 for the default's 36); "
        "with fewer the drag falls with depth, an unconverged solver (docs/validation.md, section 1)", int),
        "auto": True})
    settle_iterations: int = _spec_field(15, _positive(
        "", "solver iterations per step while the bed settles (a slow, quasi-static phase)", int))
    collision_slop: float = _spec_field(0.01, _fraction(
        "allowed overlap, in units of the mean grain diameter (pymunk's is absolute: 0.1)"))
    overlap_relaxation_time: float = _spec_field(2.5e-3, _rule(
        "s", f"must be >= {MIN_OVERLAP_RELAXATION_TIME:.6f} (pymunk's collision_bias underflows below)",
        lambda x: x >= MIN_OVERLAP_RELAXATION_TIME,
        "overlaps decay as exp(-t/tau); sets pymunk's collision_bias = exp(-1/tau)"))
    broadphase: str = _spec_field("hash", _rule(
        "", "must be 'hash' or 'tree'", lambda s: s in ("hash", "tree"),
        "collision broadphase: pymunk's spatial hash, or its default bounding-box tree", kind=str))
    substeps: int = _spec_field(8, _positive(
        "", "box2d: sub-steps per time step (its soft step's iterations; they bound the contacts' "
        "stiffness, solver.contact_hertz, to an eighth of the sub-step rate)", int))
    contact_hertz: float | str = _spec_field(AUTO, {**_positive(
        "Hz", "box2d: stiffness of a contact as the frequency of its spring, at most an eighth of the "
        "sub-step rate (Box2D caps it there; 'auto': that cap, 10 kHz at 8 sub-steps of 1e-4 s; rigid "
        "grains are the limit of high hertz)"), "auto": True})
    contact_damping_ratio: float = _spec_field(10.0, _positive(
        "1", "box2d: damping ratio of a contact's spring (Box2D's default 10: overdamped, no bounce)"))
    contact_push_speed: float = _spec_field(0.006, _positive(
        "m/s", "box2d: the largest speed at which an overlap is pushed apart (Box2D's 3 length units/s, "
        "its unit here the mean grain diameter)"))
    threads: int = _spec_field(1, _positive(
        "", "box2d: worker threads of its solver (1: none; the same spec gives the same trajectory at any "
        "count only if Box2D's determinism holds, tested)", int))

    def __post_init__(self):
        super().__post_init__()
        phases = set(self.engines)
        defaults = {f.name: f.default for f in fields(self)}
        for engine, names in (("pymunk", PYMUNK_FIELDS), ("box2d", BOX2D_FIELDS)):
            if engine in phases:
                continue
            for name in names:
                if getattr(self, name) != defaults[name]:
                    raise ConfigError(f"solver.{name} = {getattr(self, name)!r}: read by {engine} only, and "
                                      f"neither the drop (solver.engine = {self.engine!r}) nor the bed runs on it")
        cap = BOX2D_HERTZ_CAP * self.substeps / self.dt
        if "box2d" in phases and self.contact_hertz != AUTO and self.contact_hertz > cap * (1 + 1e-9):
            raise ConfigError(f"solver.contact_hertz = {self.contact_hertz!r}: Box2D caps a contact at an eighth "
                              f"of the sub-step rate, solver.substeps / solver.dt / 8 = {cap:g} Hz; raise "
                              "solver.substeps or lower it")
        if self.engine != "pymunk" and self.iterations != AUTO:
            raise ConfigError(f"solver.iterations = {self.iterations!r}: the drop's pymunk iterations; with "
                              "solver.engine = 'box2d' its sub-steps are solver.substeps")
        if self.settle_engine != "pymunk" and self.settle_iterations != defaults["settle_iterations"]:
            raise ConfigError(f"solver.settle_iterations = {self.settle_iterations!r}: pymunk's settling only "
                              f"(the bed settles on {self.settle_engine})")

    @property
    def settle_engine(self) -> str:
        """The engine that settles the bed (bed_engine, with 'same' resolved)."""
        return self.engine if self.bed_engine == "same" else self.bed_engine

    @property
    def engines(self) -> tuple[str, str]:
        """(the drop's engine, the bed's): what a drop depends on, in the order its keys hold them."""
        return self.engine, self.settle_engine

    def contact_hertz_for(self, dt: float | None = None) -> float:
        """box2d: contact_hertz [Hz], 'auto' resolved to Box2D's cap, an eighth of the sub-step rate."""
        dt = self.dt if dt is None else dt
        return BOX2D_HERTZ_CAP * self.substeps / dt if self.contact_hertz == AUTO else float(self.contact_hertz)


@dataclass(frozen=True)
class Config:
    """Everything that defines a drop: bed, projectile, drop and solver."""

    bed: BedSpec = field(default_factory=BedSpec)
    projectile: ProjectileSpec = field(default_factory=ProjectileSpec)
    drop: DropSpec = field(default_factory=DropSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)

    def __post_init__(self):
        bed, proj = self.bed, self.projectile
        if proj.diameter >= bed.width / 2:
            raise ConfigError(
                f"projectile.diameter = {proj.diameter!r}: must be less than half of bed.width ({bed.width!r})")
        if bed.fill_depth < 2 * proj.diameter:
            raise ConfigError(
                f"bed.fill_depth = {bed.fill_depth!r}: must be at least 2 projectile diameters "
                f"({2 * proj.diameter!r})")
        if abs(proj.x_offset) + proj.diameter / 2 > bed.width / 2:
            raise ConfigError(
                f"projectile.x_offset = {proj.x_offset!r}: the projectile must lie inside the container")
        name = {"polygon": "sides", "ellipse": "vertices"}.get(proj.shape)
        if self.solver.engine == "box2d" and name and getattr(proj, name) > BOX2D_MAX_VERTICES:
            raise ConfigError(f"projectile.{name} = {getattr(proj, name)!r}: solver.engine = 'box2d' takes a "
                              f"polygon of at most {BOX2D_MAX_VERTICES} vertices (Box2D's limit; use 'pymunk')")
        if bed.friction == 0 and (bed.wall_friction > 0 or proj.friction > 0):
            raise ConfigError(
                "bed.friction = 0.0: with frictionless grains, bed.wall_friction and "
                "projectile.friction must be 0 too (pymunk multiplies the shapes' values)")
        drop = self.drop
        if drop.drive == "free" and any(getattr(drop, f) != getattr(DropSpec, f) for f in DRIVE_FIELDS):
            name = next(f for f in DRIVE_FIELDS if getattr(drop, f) != getattr(DropSpec, f))
            raise ConfigError(f"drop.{name} = {getattr(drop, name)!r}: read only with drop.drive = 'constant_speed'")
        if drop.drive != "free" and self.solver.engine != "pymunk":
            raise ConfigError(f"drop.drive = {drop.drive!r}: needs solver.engine = 'pymunk' (Box2D's bindings "
                              "report no contact forces to measure it by)")
        if self.solver.collision_slop * bed.grain_diameter >= bed.min_grain_diameter / 4:
            raise ConfigError(
                f"solver.collision_slop = {self.solver.collision_slop!r}: must be below a quarter "
                "of the smallest grain diameter")
        rule = drop_iterations_rule(bed)
        if self.solver.iterations != AUTO and self.solver.iterations < rule:
            # one warning per process and message (the default filter), however many configs repeat it
            warnings.warn(f"solver.iterations = {self.solver.iterations} is below the {rule} that a pile "
                          f"{grain_layers(bed):g} grain layers deep needs (solver.iterations = 'auto' follows it)")
        travel = TOP_SPEED * math.sqrt(bed.gravity * proj.diameter) * self.solver.dt / bed.grain_diameter
        if self.solver.engine == "pymunk" and travel > MAX_STEP_TRAVEL + 1e-9:
            warnings.warn(f"solver.dt = {self.solver.dt:g} s: a projectile at 7 sqrt(g D_b) moves {travel:.2f} grain "
                          f"diameters a step, more than the {MAX_STEP_TRAVEL} converged in dt; solver.dt = "
                          f"{rule_dt(bed, proj):.3g} s keeps to it (docs/resolution.md)")

    @property
    def drop_iterations(self) -> int:
        """The solver iterations per step the drop runs: solver.iterations, or the rule's for this bed."""
        return drop_solver_iterations(self.solver, self.bed)

    def replace(self, **sections: Any) -> "Config":
        """A copy with some fields changed: ``cfg.replace(drop={"height": 0.2})``."""
        new = {}
        for name, changes in sections.items():
            new[name] = dataclasses.replace(getattr(self, name), **changes)
        return dataclasses.replace(self, **new)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {f.name: dataclasses.asdict(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Config":
        """Build from nested dicts; unknown sections or keys are a ConfigError."""
        if not isinstance(data, dict):
            raise ConfigError("configuration: must be a table of sections")
        sections = {f.name: f.default_factory for f in fields(cls)}
        kwargs = {}
        for name, values in data.items():
            if name not in sections:
                raise ConfigError(f"{name}: unknown section{did_you_mean(name, sections)}")
            spec_cls = sections[name]
            if not isinstance(values, dict):
                raise ConfigError(f"{name}: must be a table of fields")
            known = [f.name for f in fields(spec_cls)]
            for key in values:
                if key not in known:
                    raise ConfigError(f"{name}.{key}: unknown field{did_you_mean(key, known)}")
            kwargs[name] = spec_cls(**values)
        return cls(**kwargs)

    def to_toml(self, comments: bool = True) -> str:
        """The configuration as TOML; with comments, each field's unit and meaning."""
        return commented_toml(self, comments)


def drop_solver_iterations(solver: SolverSpec, bed: BedSpec) -> int:
    """solver.iterations, with 'auto' resolved by :func:`drop_iterations_rule` for ``bed``."""
    return drop_iterations_rule(bed) if solver.iterations == AUTO else int(solver.iterations)


def quick_config(**sections: Any) -> Config:
    """A small configuration that settles in about a second: 4 mm grains in a 6 cm box, a 1.2 cm projectile.

    For trying a script or a pipeline (``--quick``) and for tests. Its projectile is 3 grains across,
    far too coarse for the continuum force law: its numbers are not results.

    >>> quick_config(drop={"height": 0.05}).bed.width
    0.06
    """
    base = Config().replace(
        bed={"grain_diameter": 0.004, "width": 0.06, "fill_depth": 0.03, "max_settle_time": 1.5},
        projectile={"diameter": 0.012},
        drop={"max_time": 0.4},
    )
    return base.replace(**sections) if sections else base
