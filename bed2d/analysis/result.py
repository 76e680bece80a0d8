"""The whole analysis: :func:`analyze` runs the recipe, :class:`ForceLawResult` holds what it finds.

Read results through the object's attributes (typed, with units in their
docstrings); :meth:`ForceLawResult.to_json` is for files (forcelaw.json).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np

from ..spec import G
from .collapse import friction_collapse
from .consequences import Consequences, consequences
from .drops import AnalysisError, AnalysisOptions, DropData, drop_data, one_experiment
from .fixed_depths import (DepthPoints, DepthScatter, depth_drift, depth_drift_interval, depth_points,
                           depth_scatter, joint_fit, per_depth_fits, widest_error)
from .closure import LawComparison, compare_laws
from .resampling import between_realizations, bootstrap
from .transient import DEFINITION as TRANSIENT_DEFINITION, transient_table

PAPER_3D = {
    "source": "Katsuragi & Durian, Nature Physics 3, 420 (2007): 1-inch steel sphere into glass beads",
    "D_b": 0.0254, "m": 0.0692, "d1": 0.087, "d1_err": 0.007, "k_over_m": 1040.0, "k_over_m_err": 10.0,
    "rho_g": 1520.0, "mu": 0.45, "packing_fraction": 0.59,
    "drag_coefficient_C": 0.8,   # m/d1 = C rho_g D_b^2
    "friction_coefficient_kappa": 20.0,  # k = kappa mu rho_g g D_b^2
}
"""The seed paper's numbers (SI units): the one place they are typed in."""


def _pair(x) -> tuple[float, float]:
    return (float(x[0]), float(x[1]))


def _inverse(ci) -> tuple[float, float]:
    """The interval of 1/c from that of c (inf where c is not positive)."""
    return tuple(1 / x if x > 0 else math.inf for x in ci[::-1])


@dataclass(frozen=True)
class DepthCoefficient:
    """The fit at one fixed depth: the joint fit's F_i/m, and the v^2 coefficient of this depth alone."""

    depth: float                     # z_i [m], < 0 in the bed
    n_drops: int                     # drops that pass through its band
    F_over_m: float                  # joint fit [m/s^2]
    F_over_m_ci68: tuple[float, float]
    c: float                         # this depth alone [1/m], NaN if not fitted
    c_se: float                      # its least-squares error [1/m]
    c_std: float                     # its bootstrap error over drops [1/m]
    c_ci68: tuple[float, float]
    c_std_realizations: float        # from resampling whole beds [1/m] (NaN below MIN_REALIZATIONS)

    @property
    def error(self) -> float:
        """The wider of the errors over drops and over realizations [1/m]: the one check (c) uses."""
        return widest_error(self.c_std, self.c_std_realizations)

    @property
    def fitted(self) -> bool:
        return math.isfinite(self.c)


@dataclass
class ForceLawResult:
    """Everything the analysis finds (SI units). See the properties; :meth:`to_json` for files."""

    options: AnalysisOptions
    diameter: float
    depths: np.ndarray
    points: DepthPoints
    joint: dict
    per_depth: list[dict]
    bootstrap: dict
    realizations: dict
    collapse: dict
    laws: Consequences
    drops: list[DropData] = field(repr=False)
    bed: dict = field(default_factory=dict)
    closure: LawComparison | None = None   # the closed laws (analyze(..., close=True))

    # --- scales and the drops ---
    @property
    def gravity(self) -> float:
        """g of the drops [m/s^2] (one for all: analyze refuses a mix)."""
        return self.drops[0].gravity

    @property
    def T_c(self) -> float:
        """sqrt(D_b/g) [s]."""
        return math.sqrt(self.diameter / self.gravity)

    @property
    def V_c(self) -> float:
        """sqrt(g D_b) [m/s]."""
        return math.sqrt(self.gravity * self.diameter)

    @property
    def seeds(self) -> list[int]:
        return sorted({d.seed for d in self.drops})

    def per_drop(self, name: str) -> np.ndarray:
        """One number of every drop, in the analysis' order: height, impact_speed, final_depth, stop_time,
        accel_jump (SI units) or seed."""
        return np.array([getattr(d, name) for d in self.drops])

    # --- drag: the v^2 coefficient c = 1/d1 ---
    @property
    def c(self) -> float:
        """Joint v^2 coefficient c = 1/d1 [1/m]."""
        return self.joint["c"]

    @property
    def c_std(self) -> float:
        """Bootstrap error of c over drops [1/m]."""
        return self.bootstrap["c"]["std"]

    @property
    def c_ci68(self) -> tuple[float, float]:
        return _pair(self.bootstrap["c"]["ci68"])

    @property
    def c_ci95(self) -> tuple[float, float]:
        return _pair(self.bootstrap["c"]["ci95"])

    @property
    def c_se_realizations(self) -> float:
        """Standard error of c over bed realizations, each fitted alone [1/m] (NaN below MIN_REALIZATIONS)."""
        return self.realizations["c_se"]

    @property
    def n_realizations(self) -> int:
        return self.realizations["n"]

    @property
    def drag_length(self) -> float:
        """d1 [m] from the joint fit (inf if the v^2 coefficient is not positive)."""
        return 1 / self.c if self.c > 0 else math.inf

    @property
    def d1_ci68(self) -> tuple[float, float]:
        return _inverse(self.c_ci68)

    @property
    def d1_ci95(self) -> tuple[float, float]:
        return _inverse(self.c_ci95)

    @cached_property
    def fixed_depths(self) -> list[DepthCoefficient]:
        boot, out = self.bootstrap, []
        for i, (z, p) in enumerate(zip(self.depths, self.per_depth)):
            std, ci = boot["per_depth_c"]["std"], boot["per_depth_c"]["ci68"]
            out.append(DepthCoefficient(
                depth=float(z), n_drops=int(np.sum(self.points.depth == i)),
                F_over_m=float(self.joint["F_over_m"][i]),
                F_over_m_ci68=(boot["F_over_m"]["ci68"][0][i], boot["F_over_m"]["ci68"][1][i]),
                c=p["c"], c_se=p["c_se"], c_std=std[i] if std else math.nan,
                c_ci68=(ci[0][i], ci[1][i]) if ci else (math.nan, math.nan),
                c_std_realizations=self.realizations["per_depth_c_std"][i]))
        return out

    @property
    def depth_drift(self) -> float:
        """Mean c of the deeper half of the fixed depths over that of the shallower half (1: no drift)."""
        return float(depth_drift([p.c for p in self.fixed_depths]))

    @cached_property
    def _drift_interval(self) -> dict:
        return depth_drift_interval([p.c for p in self.fixed_depths], [p.error for p in self.fixed_depths])

    @property
    def depth_drift_ci95(self) -> tuple[float, float]:
        """Fieller's 95 % interval of the drift, from the per-depth errors."""
        return _pair(self._drift_interval["ci"])

    @property
    def depth_drift_sigmas(self) -> float:
        """The two halves' difference over its error."""
        return self._drift_interval["sigmas"]

    @cached_property
    def depth_scatter(self) -> DepthScatter:
        """The per-depth c about one value, beyond their errors."""
        return depth_scatter([p.c for p in self.fixed_depths], [p.error for p in self.fixed_depths])

    # --- friction: F = k|z| ---
    @property
    def k_over_m(self) -> float:
        """k/m of the linear friction F = k|z| [1/s^2]."""
        return self.collapse["k_over_m"]

    @property
    def k_over_m_ci68(self) -> tuple[float, float]:
        return _pair(self.bootstrap["k_over_m"]["ci68"])

    @property
    def k_over_m_ci95(self) -> tuple[float, float]:
        return _pair(self.bootstrap["k_over_m"]["ci95"])

    @property
    def k_over_m_se_realizations(self) -> float:
        """Standard error of k/m over bed realizations [1/s^2] (NaN below MIN_REALIZATIONS)."""
        return self.realizations["k_over_m_se"]

    @cached_property
    def entry_transient(self) -> list[dict]:
        """The entry transient per impact speed: mean and error over realizations (SI units)."""
        return transient_table(self.drops)

    @cached_property
    def two_d_coefficients(self) -> dict:
        """C and kappa of m v^2/d1 = C rho_A D_b v^2 and k = kappa mu rho_A g D_b ({} without the bed's numbers)."""
        return two_d_coefficients(self)

    def to_json(self) -> dict:
        return to_json(self)


def analyze(runs, options: AnalysisOptions | None = None, bed: dict | None = None,
            close: bool = False) -> ForceLawResult:
    """The force-law decomposition of ``runs`` (:class:`bed2d.record.Run` objects, or DropData).

    close: also fit the laws of :mod:`.closure` and integrate them back onto the drops (seconds).
    Raises :class:`AnalysisError` when the drops cannot carry it, or come from different configurations
    (anything but the seed, the height and the impact point differs).
    """
    opts = options or AnalysisOptions()
    drops = [r if isinstance(r, DropData) else drop_data(r, opts.acceleration) for r in runs]
    drops = [d for d in drops if math.isfinite(d.stop_time)]
    drops.sort(key=lambda d: (d.seed, d.height, d.label))  # the bootstrap must not depend on input order
    if len(drops) < 3:
        raise AnalysisError(f"analysis needs at least 3 drops that came to rest, got {len(drops)}")
    one_experiment(drops)
    diameter = drops[0].diameter
    depths = -np.asarray(opts.depths_in_diameters) * diameter
    points = depth_points(drops, depths, opts.band_in_diameters * diameter)
    counts = np.bincount(points.depth, minlength=len(depths))
    keep = counts >= opts.min_runs_per_depth
    points = points.subset(keep[points.depth])
    if keep.sum() < 2:
        raise AnalysisError("fewer than 2 fixed depths are reached by enough drops: "
                            f"counts per depth {counts.tolist()}, need {opts.min_runs_per_depth}")
    n_depths = len(depths)
    joint = joint_fit(points, n_depths)
    g = drops[0].gravity
    collapse = friction_collapse(drops, joint["c"], diameter, opts, g)
    return ForceLawResult(
        options=opts, diameter=diameter, depths=depths, points=points, joint=joint,
        per_depth=per_depth_fits(points, n_depths), bootstrap=bootstrap(drops, points, n_depths, opts),
        realizations=between_realizations(drops, points, n_depths, opts), collapse=collapse,
        laws=consequences(drops, collapse["k_over_m"], 1 / joint["c"] if joint["c"] > 0 else math.inf, g),
        drops=drops, bed=bed or {},
        closure=compare_laws(drops, n_resamples=min(opts.n_bootstrap, 200), seed=opts.seed) if close else None)


def to_json(res: ForceLawResult) -> dict:
    """forcelaw.json: every number with its unit, and in dimensionless form (D_b, g, T_c = sqrt(D_b/g))."""
    D, tc, laws, g = res.diameter, res.T_c, res.laws, res.gravity
    per_depth = [{
        "depth": p.depth, "depth/D_b": p.depth / D, "n_drops": p.n_drops,
        "F_over_m": p.F_over_m, "F_over_m_ci68": list(p.F_over_m_ci68), "F_over_mg": p.F_over_m / g,
        "d1_alone": 1 / p.c if p.c > 0 else (math.inf if p.fitted else math.nan),
        "c_alone": p.c, "c_alone_se": p.c_se, "c_alone_std": p.c_std, "c_alone_ci68": list(p.c_ci68),
        # from resampling whole bed realizations (NaN below MIN_REALIZATIONS)
        "c_alone_std_realizations": p.c_std_realizations,
    } for p in res.fixed_depths]
    k_m, d1 = res.k_over_m, res.drag_length
    return {
        "units": {"length": "m", "time": "s", "acceleration": "m/s^2", "c": "1/m", "k_over_m": "1/s^2"},
        "projectile_diameter": D, "g": g, "T_c": tc, "V_c": res.V_c,
        "options": asdict(res.options),
        "n_drops": len(res.drops), "seeds": res.seeds,
        "drag": {
            "c": res.c, "c_se": res.joint["c_se"], "c_std": res.c_std, "c_ci68": list(res.c_ci68),
            "c_ci95": list(res.c_ci95), "d1": d1, "d1_ci68": list(res.d1_ci68), "d1_ci95": list(res.d1_ci95),
            "d1/D_b": d1 / D, "d1/D_b_ci68": [x / D for x in res.d1_ci68],
            "joint_fit_r2": res.joint["r2"], "joint_fit_rms_residual": res.joint["rms_residual"],
            "n_points": res.joint["n_points"],
            "c_se_realizations": res.c_se_realizations, "n_realizations": res.n_realizations,
            # deep half over shallow half of the per-depth c; 1 = no drift; Fieller's interval
            "depth_drift": res.depth_drift, "depth_drift_ci95": list(res.depth_drift_ci95),
            "depth_drift_sigmas": res.depth_drift_sigmas,
            "depth_scatter": res.depth_scatter.to_dict(),
        },
        "fixed_depths": per_depth,
        "friction": {
            "k_over_m": k_m, "k_over_m_ci68": list(res.k_over_m_ci68), "k_over_m_ci95": list(res.k_over_m_ci95),
            "(k/m)/(g/D_b)": k_m * D / g, "(k/m)/(g/D_b)_ci68": [x * D / g for x in res.k_over_m_ci68],
            "k_over_m_se_realizations": res.k_over_m_se_realizations,
            "form_d0": res.collapse["d0"], "form_d0/D_b": res.collapse["d0"] / D,
            "rms_residual_linear": res.collapse["rms_residual_linear"],
            "rms_residual_form": res.collapse["rms_residual_form"],
            "scatter_between_drops": res.collapse["scatter_between_drops"],
        },
        "stop_time": {**laws.stop_time.to_dict(), "fast_mean/T_c": laws.stop_time.fast_mean / tc},
        "accel_jump_vs_depth": {**laws.accel_jump_vs_depth.to_dict(),
                                "expected_slope_k_over_m": k_m, "expected_intercept": -g},
        "depth_vs_total_drop": {**laws.depth_vs_total_drop.to_dict(), "d0/D_b": laws.depth_vs_total_drop.d0 / D},
        "depth_vs_speed": {**laws.depth_vs_speed.to_dict(), "d0/D_b": laws.depth_vs_speed.intercept / D,
                           "alpha/T_c": laws.depth_vs_speed.slope / tc},
        "predicted_depth_rel_error_rms": laws.predicted_depth_rel_error_rms,
        "bootstrap_resamples": res.bootstrap["n_resamples"],
        "per_drop": {**{name: res.per_drop(name).tolist() for name in
                        ("impact_speed", "final_depth", "stop_time", "accel_jump", "height")},
                     "total_drop": (res.per_drop("height") + res.per_drop("final_depth")).tolist(),
                     "seed": res.per_drop("seed").tolist(),
                     "predicted_final_depth": laws.predicted_final_depth.tolist()},
        "bed": res.bed,
        "paper_3d": {**PAPER_3D, "d1/D_b": PAPER_3D["d1"] / PAPER_3D["D_b"],
                     "(k/m)/(g/D_b)": PAPER_3D["k_over_m"] * PAPER_3D["D_b"] / G},
        "two_d_coefficients": res.two_d_coefficients,
        "entry_transient": {"per_speed": res.entry_transient, "definition": TRANSIENT_DEFINITION},
        **(res.closure.to_json(D) if res.closure else {}),
    }


def two_d_coefficients(res: ForceLawResult) -> dict:
    """C and kappa of the 2D forms m v^2/d1 = C rho_A D_b v^2 and k = kappa mu rho_A g D_b.

    Needs the bed's area fraction, grain and projectile densities and friction
    (taken from ``res.bed``, filled by the caller from the runs' configuration).
    """
    b = res.bed
    need = ("area_fraction", "grain_density", "projectile_density", "friction")
    if not all(b.get(k) is not None for k in need):
        return {}
    rho_a = b["area_fraction"] * b["grain_density"]  # per unit thickness, like the masses
    mass_per_thickness = b["projectile_density"] * math.pi * res.diameter**2 / 4
    d1 = res.drag_length
    return {
        "C": mass_per_thickness / (d1 * rho_a * res.diameter) if math.isfinite(d1) else math.nan,
        "kappa": res.k_over_m * mass_per_thickness / (b["friction"] * rho_a * res.gravity * res.diameter)
        if b["friction"] > 0 else math.nan,
        "note": f"2D analogues of the paper's m/d1 = {PAPER_3D['drag_coefficient_C']:g} rho_g D_b^2 and "
                f"k = {PAPER_3D['friction_coefficient_kappa']:g} mu rho_g g D_b^2",
    }
