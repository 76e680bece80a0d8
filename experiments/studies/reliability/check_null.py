"""How often `bed2d check` fails when the force law holds exactly: the false-alarm rate of its verdicts.

    python experiments/studies/reliability/check_null.py [--sets 200] [--pattern none|default] [--beds 6] [--workers 2] [--out DIR]

Each synthetic set has the check's shape: 6 bed realizations (--beds) x 8 impact speeds
0-7 sqrt(g D_b), projectile D_b = 1.6 cm. Every drop is integrated (RK4, dt =
1e-4 s, as recorded by bed2d) from

    a + g = F0 + k |z| + c(z) v^2        while moving down, then at rest,

with k and c drawn per bed (the beds differ) and c(z) larger above 0.5 D_b (the
impact transient). The recorded a gets noise sized like the simulation's: a
force noise proportional to a + g with a 1 ms correlation time, plus per-step
noise. The parameters are fitted to the default's drops (the constants below
say how). The drops then go through the same analysis and trend checks as
`bed2d check`.

--pattern none: from 0.5 D_b down c is one value, so the law of the paper
holds exactly at the fixed depths and every failure of check (c) is a false
alarm.
--pattern default: c(z)/c follows the nine-depth profile that the default's
256 centre-line drops measure (docs/validation.md, section 1): how often one set of 48
drops catches that pattern.

The noise is on the recorded a only; z and v are the law's own. So the study
speaks to check (c) (and (d)); (b), (e) and (f) see noiseless stop times and
depths, spread only by the beds. Writes ``check_null_<pattern>.csv`` (one row
per set) and ``.md`` into --out (default experiments/output/check_null). Same
arguments, same numbers.
"""

from __future__ import annotations

import argparse
import csv
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal, stats

from bed2d.analysis import AnalysisOptions, DropData, analyze, widest_error
from bed2d.record import atomic_write
from bed2d.spec import G
from bed2d.record.trajectory import Trajectory, summarize
from bed2d.analysis.trends import check_trends

D_B = 0.016                       # m, the default projectile
V_C = math.sqrt(G * D_B)          # m/s
DT = 1e-4                         # s, the default time step
SPEEDS = np.linspace(0.0, 7.0, 8) * V_C   # bed2d check's 8 impact speeds
N_BEDS = 6                        # bed2d check's default seeds 1-6

# The law's parameters, fitted to the check's 48 default drops (seeds 1-6): with them the projectile
# passes 0.25-1.25 D_b within 0.05 m/s rms of the simulation's mean speed at every impact speed, and
# stops within 0.1 D_b of its mean final depths (0.71-2.35 D_b), so as many drops reach each fixed
# depth, as fast. Above 0.5 D_b the drag is SURFACE_BOOST times larger at the surface, falling to c at
# 0.5 D_b (the impact transient that the fixed depths leave out); from 0.5 D_b down c is one value.
C = 0.456 / D_B                   # m^-1: D_b/d1 = 0.456, the check's joint value
K_OVER_M = 619.0                  # s^-2
F0 = 5.96                         # m/s^2: F(z)/m = F0 + k|z|
SURFACE_BOOST = 6.35
# Noise on the recorded a, sized like the simulation's (256 default drops): at the fixed depths the
# band means of a + g scatter about the fitted law by about half the law's value at every speed
# (force chains), with little correlation between depths 0.125 D_b apart, and the per-step residual
# has a lag-1 correlation of 0.59. Here: (a + g) times an Ornstein-Uhlenbeck factor of standard
# deviation FORCE_NOISE and correlation time NOISE_TIME, plus AR(1) noise of STEP_NOISE.
FORCE_NOISE = 0.65
NOISE_TIME = 1e-3                 # s
STEP_NOISE = 20.0                 # m/s^2
STEP_LAG1 = 0.59
# Bed to bed: log-normal spreads of k and c. With 5 % and 8 % the synthetic sets match the default's
# 5 sets of 48 drops in the spread of final depths at one height (0.06-0.07 against 0.05-0.10 D_b),
# the depth-speed R^2 (0.98 against 0.97-0.98) and the spread of single-bed fits (d1 25-38 % against
# 32-41 %, k/m 5-12 % against 6-12 %: mostly fit noise). Their per-depth errors come out 10-20 %
# smaller than the default's (0.09-0.16 against 0.10-0.17 D_b/d1 over drops).
BED_SPREAD_K = 0.05
BED_SPREAD_C = 0.08

# c(z)/c at 0.5, 0.625, ..., 1.5 D_b: the default's 256 drops (docs/validation.md, section 1) over their mean
DEFAULT_PROFILE_DEPTHS = np.arange(0.5, 1.5001, 0.125)
DEFAULT_PROFILE = np.array([0.54, 0.41, 0.56, 0.45, 0.45, 0.46, 0.81, 0.40, 0.61])
DEFAULT_PROFILE = DEFAULT_PROFILE / DEFAULT_PROFILE.mean()
PATTERNS = ("none", "default")


@dataclass(frozen=True)
class NullSpec:
    pattern: str = "none"
    beds: int = N_BEDS
    force_noise: float = FORCE_NOISE
    step_noise: float = STEP_NOISE
    bed_spread_c: float = BED_SPREAD_C
    bed_spread_k: float = BED_SPREAD_K
    n_bootstrap: int = 300

    def __post_init__(self):
        if self.pattern not in PATTERNS:
            raise ValueError(f"pattern = {self.pattern!r}: must be one of {', '.join(PATTERNS)}")
        if self.beds < 3:
            raise ValueError(f"beds = {self.beds!r}: must be >= 3 (errors over realizations need 3)")
        for name in ("force_noise", "step_noise", "bed_spread_c", "bed_spread_k"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be >= 0")


def drag_profile(depth: np.ndarray, pattern: str) -> np.ndarray:
    """c(z)/c at depths -z >= 0 [m]: 1, or the default's profile (held flat outside 0.5-1.5 D_b)."""
    if pattern == "none":
        return np.ones_like(depth)
    return np.interp(depth / D_B, DEFAULT_PROFILE_DEPTHS, DEFAULT_PROFILE)


def surface_boost(depth: np.ndarray) -> np.ndarray:
    """The drag's excess above 0.5 D_b: SURFACE_BOOST at the surface, 1 from 0.5 D_b down."""
    return 1 + SURFACE_BOOST * np.clip(1 - depth / (0.5 * D_B), 0.0, None) ** 2


def integrate(k: float, c: float, pattern: str, rest_time: float = 0.02) -> list[dict]:
    """The 8 drops of one bed, all at once (RK4): t, z, v, a (noiseless) from first contact, then rest_time at rest."""
    n = len(SPEEDS)
    z, v = np.zeros(n), -SPEEDS - 1e-9
    moving = np.ones(n, dtype=bool)

    def accel(z, v):
        s = np.abs(z)
        return -G + F0 + k * s + c * surface_boost(s) * drag_profile(s, pattern) * v**2

    rows_z, rows_v, rows_a = [z.copy()], [v.copy()], [accel(z, v)]
    stopped_at = np.full(n, -1)
    step = 0
    while moving.any():
        step += 1
        k1z, k1v = v, accel(z, v)
        k2z, k2v = v + DT / 2 * k1v, accel(z + DT / 2 * k1z, v + DT / 2 * k1v)
        k3z, k3v = v + DT / 2 * k2v, accel(z + DT / 2 * k2z, v + DT / 2 * k2v)
        k4z, k4v = v + DT * k3v, accel(z + DT * k3z, v + DT * k3v)
        zn = z + DT / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
        vn = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        done = moving & (vn >= 0)                 # v rises through 0: stoppage
        stopped_at[done] = step
        moving &= ~done
        z, v = np.where(moving | done, zn, z), np.where(moving, vn, 0.0)
        rows_z.append(z.copy()), rows_v.append(v.copy()), rows_a.append(np.where(moving, accel(z, v), 0.0))
        if step > 100_000:
            raise RuntimeError("a synthetic drop did not stop within 10 s")
    n_rest = int(round(rest_time / DT))
    zs, vs, as_ = np.array(rows_z), np.array(rows_v), np.array(rows_a)
    return [{"t": np.arange(m + 1 + n_rest) * DT,
             "z": np.concatenate([zs[:m + 1, i], np.full(n_rest, zs[m, i])]),
             "v": np.concatenate([vs[:m + 1, i], np.zeros(n_rest)]),
             "a": np.concatenate([as_[:m + 1, i], np.zeros(n_rest)]),
             "moving_steps": int(m)}
            for i, m in enumerate(stopped_at)]


def ar1_noise(rng: np.random.Generator, n: int, sd: float, lag1: float) -> np.ndarray:
    """Stationary AR(1) noise of standard deviation sd and lag-1 correlation lag1 (an OU process, sampled)."""
    return sd * signal.lfilter([math.sqrt(1 - lag1**2)], [1.0, -lag1], rng.standard_normal(n),
                               zi=[lag1 * rng.standard_normal()])[0]


def synthetic_set(index: int, spec: NullSpec) -> list[DropData]:
    """Set number ``index``: 6 beds x 8 speeds; the same index and spec give the same drops."""
    rng = np.random.default_rng([index, PATTERNS.index(spec.pattern)])
    drops = []
    for bed in range(spec.beds):
        k = K_OVER_M * math.exp(spec.bed_spread_k * rng.standard_normal())
        c = C * math.exp(spec.bed_spread_c * rng.standard_normal())
        for v0, law in zip(SPEEDS, integrate(k, c, spec.pattern)):
            m, a = law["moving_steps"], law["a"].copy()
            a[:m] += ((a[:m] + G) * ar1_noise(rng, m, spec.force_noise, math.exp(-DT / NOISE_TIME))
                      + ar1_noise(rng, m, spec.step_noise, STEP_LAG1))
            traj = Trajectory(t=law["t"], z=law["z"], v=law["v"], a=a, f_contact=np.zeros_like(a),
                              x=np.zeros_like(a), mass=1.0, diameter=D_B, height=v0**2 / (2 * G),
                              rest_speed=0.02, smoothing_time=0.004)
            s = summarize(traj)
            drops.append(DropData(t=traj.t, z=traj.z, v=traj.v, a=traj.a, a_smooth=traj.a_smooth, diameter=D_B,
                                  height=traj.height, impact_speed=float(v0), final_depth=s.final_depth,
                                  stop_time=s.stop_time, accel_jump=s.accel_jump, seed=bed + 1))
    return drops


def check_set(index: int, spec: NullSpec) -> dict:
    """The analysis and the trend checks on one synthetic set: a CSV row."""
    res = analyze(synthetic_set(index, spec), AnalysisOptions(n_bootstrap=spec.n_bootstrap))
    trends = {t.label: t.passed for t in check_trends(res)}
    j = res.to_json()
    row = {"set": index, **trends, "D_b/d1": j["drag"]["c"] * D_B}
    for p in j["fixed_depths"]:
        z = f"{abs(p['depth/D_b']):g}"
        row[f"c_{z}"] = p["c_alone"] * D_B
        row[f"err_{z}"] = widest_error(p.get("c_alone_std"), p.get("c_alone_std_realizations")) * D_B
    row["chi2"] = j["drag"]["depth_scatter"]["chi2"]
    row["deep/shallow"] = j["drag"]["depth_drift"]
    return row


def rate(k: int, n: int) -> str:
    """k of n with its 95 % (Clopper-Pearson) interval."""
    ci = stats.binomtest(k, n).proportion_ci(0.95)
    return f"{k} of {n} ({k / n:.1%}, 95 % interval {ci.low:.1%}-{ci.high:.1%})"


def to_markdown(rows: list[dict], spec: NullSpec) -> str:
    labels = [k for k in rows[0] if k.startswith("(") or k == "runs"]
    n = len(rows)
    what = ("one c at every depth: the law holds exactly" if spec.pattern == "none"
            else "c(z) following the default's nine-depth profile")
    lines = [f"# bed2d check on synthetic sets: {what}", "",
             f"{n} sets of {spec.beds} beds x {len(SPEEDS)} speeds; force noise {spec.force_noise:.0%} of "
             f"a + g ({NOISE_TIME * 1e3:g} ms), step noise {spec.step_noise:g} m/s^2; bed-to-bed spread "
             f"{spec.bed_spread_k:.0%} in k, {spec.bed_spread_c:.0%} in c; {spec.n_bootstrap} bootstrap resamples.", "",
             "| trend | failed |", "|---|---|"]
    lines += [f"| {x} | {rate(sum(not r[x] for r in rows), n)} |" for x in labels]
    depths = [k[2:] for k in rows[0] if k.startswith("c_")]
    lines += ["", "Per depth (D_b/d1): mean of the sets, their standard deviation, and the mean error the check "
              "used:", "",
              "| z/D_b | mean | sd between sets | mean error |", "|---|---|---|---|"]
    for z in depths:
        c, e = np.array([r[f"c_{z}"] for r in rows]), np.array([r[f"err_{z}"] for r in rows])
        lines.append(f"| {z} | {np.nanmean(c):.3f} | {np.nanstd(c):.3f} | {np.nanmean(e):.3f} |")
    joint = np.array([r["D_b/d1"] for r in rows])
    lines += ["", f"Joint D_b/d1: {joint.mean():.3f} (sd between sets {joint.std():.3f}; "
              f"input {C * D_B:.3f} times the profile's mean)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", type=int, default=200, help="synthetic sets, each --beds x 8 drops (default 200)")
    p.add_argument("--pattern", default="none", choices=PATTERNS)
    p.add_argument("--beds", type=int, default=N_BEDS, help="bed realizations per set (default 6, as bed2d check)")
    p.add_argument("--force-noise", type=float, default=FORCE_NOISE, help="relative noise on a + g")
    p.add_argument("--bed-spread-c", type=float, default=BED_SPREAD_C, help="log-normal spread of c between beds")
    p.add_argument("--bootstrap", type=int, default=300)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "output" / "check_null")
    args = p.parse_args(argv)
    if args.sets < 1:
        p.error(f"--sets {args.sets}: must be >= 1")
    try:
        spec = NullSpec(pattern=args.pattern, beds=args.beds, force_noise=args.force_noise,
                        bed_spread_c=args.bed_spread_c, n_bootstrap=args.bootstrap)
    except ValueError as e:
        p.error(str(e))
    with ProcessPoolExecutor(args.workers) as pool:
        rows = []
        for row in pool.map(check_set, range(args.sets), [spec] * args.sets):
            rows.append(row)
            if len(rows) % 20 == 0:
                print(f"{len(rows)} of {args.sets} sets", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / (f"check_null_{spec.pattern}" + (f"_{spec.beds}beds" if spec.beds != N_BEDS else ""))
    with atomic_write(stem.with_suffix(".csv")) as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    text = to_markdown(rows, spec)
    with atomic_write(stem.with_suffix(".md")) as f:
        f.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
