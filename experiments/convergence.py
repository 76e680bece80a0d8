"""Convergence of the force-law numbers against the numerical and container settings.

    python experiments/convergence.py [--out experiments/output/convergence] [--seeds 1 2 3] [--heights 8]

One setting at a time is changed from the default configuration (time step,
solver iterations, collision slop, container width, fill depth, grains per
projectile diameter) and the same drops are run: seeds x impact speeds
0..7 sqrt(g D_b). For each setting it reports final depth at the fastest
impact, stop time of the fast half, d1, k/m and the per-depth v^2
coefficients, with error bars from the realizations (bootstrap over drops;
standard error over seeds for the depth), and the change against the default.

Writes ``convergence.csv``, ``convergence.png`` and ``convergence.md`` (the
verdict: which settings change the results by less than 5 %) in --out.
Finished drops are kept, so running it again only adds what is missing.
Takes about 50 minutes on 2 cores with the default arguments at the
60-iteration default (stop 15: 6 minutes for the 24 beds, 41 for 269 drops).
With 3 realizations per setting the d1 and k/m columns cannot resolve 5 %:
the paired study on 32 realizations (experiments/drop_solver.py,
docs/validation.md 1d) is the evidence for the solver settings.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bed2d.analysis import AnalysisOptions, analyze
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.spec import G, Config, load_config
from bed2d.sweep import drop_configs, heights_for_speeds, run_drops

TOLERANCE = 0.05
"""A setting is converged when the finer value changes every quantity by less than this (relative)."""


@dataclass(frozen=True)
class Variation:
    """One setting changed from the default: ``field`` is "section.name", or "grains_per_diameter"."""

    field: str
    values: tuple
    finer: str  # which way is "more accurate": "smaller" or "larger"


VARIATIONS = (
    Variation("solver.dt", (2e-4, 1e-4, 5e-5, 2.5e-5), "smaller"),
    Variation("solver.iterations", (15, 30, 60, 120), "larger"),  # the drop phase's; settling keeps settle_iterations
    Variation("solver.collision_slop", (0.01, 0.005), "smaller"),
    Variation("bed.width", (0.128, 0.192, 0.256), "larger"),
    Variation("bed.fill_depth", (0.072, 0.144), "larger"),
    Variation("grains_per_diameter", (8, 12), "larger"),
)


def vary(base: Config, field: str, value) -> Config:
    if field == "grains_per_diameter":
        return base.replace(bed={"grain_diameter": base.projectile.diameter / value})
    section, name = field.split(".")
    return base.replace(**{section: {name: value}})


def current(base: Config, field: str):
    if field == "grains_per_diameter":
        return round(base.projectile.diameter / base.bed.grain_diameter, 6)
    section, name = field.split(".")
    return getattr(getattr(base, section), name)


def measure(runs, base: Config, options: AnalysisOptions) -> dict:
    """The quantities compared between settings, with their error bars."""
    D = base.projectile.diameter
    ok = [r for r in runs if r.ok]
    row = {"n_drops": len(runs), "n_ok": len(ok)}
    if len(ok) < 3:
        return row
    res = analyze(ok, options)
    j = res.to_json()
    top = max(r.config.drop.height for r in ok)
    depths = np.array([r.summary.final_depth for r in ok if r.config.drop.height == top]) / D
    row.update({
        "depth_top/D_b": float(depths.mean()),
        "depth_top/D_b_err": float(depths.std(ddof=1) / math.sqrt(len(depths))) if len(depths) > 1 else float("nan"),
        "t_stop_fast/T_c": j["stop_time"]["fast_mean/T_c"],
        "t_stop_fast/T_c_err": j["stop_time"]["fast_mean/T_c"] * j["stop_time"]["fast_rel_spread"]
        / math.sqrt(max(1, j["stop_time"].get("n_fast", 1))),
        "d1/D_b": j["drag"]["d1/D_b"],
        "d1/D_b_lo": j["drag"]["d1/D_b_ci68"][0], "d1/D_b_hi": j["drag"]["d1/D_b_ci68"][1],
        "(k/m)/(g/D_b)": j["friction"]["(k/m)/(g/D_b)"],
        "(k/m)/(g/D_b)_lo": j["friction"]["(k/m)/(g/D_b)_ci68"][0],
        "(k/m)/(g/D_b)_hi": j["friction"]["(k/m)/(g/D_b)_ci68"][1],
        "wall_time_per_drop": float(np.mean([r.wall_time for r in ok])),
    })
    for p in j["fixed_depths"]:  # the depth drift of the drag: c_i D_b at each depth
        row[f"cD_b@z={abs(p['depth/D_b']):.2f}D_b"] = p["c_alone"] * D if p["c_alone"] is not None else float("nan")
    row["depth_drift"] = j["drag"]["depth_drift"]  # deep half over shallow half; 1 = no drift
    row["depth_drift_lo"], row["depth_drift_hi"] = j["drag"]["depth_drift_ci95"]
    return row


QUANTITIES = ("depth_top/D_b", "t_stop_fast/T_c", "d1/D_b", "(k/m)/(g/D_b)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/convergence"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--heights", type=int, default=8)
    ap.add_argument("--max-speed", type=float, default=7.0, help="in units of sqrt(g D_b)")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--only", nargs="+", help="vary only these fields")
    ap.add_argument("--depths", type=float, nargs="+", help="fixed depths of the fits / D_b (default: the analysis's)")
    args = ap.parse_args()
    base = load_config(args.config)
    heights = heights_for_speeds(base.projectile.diameter, args.max_speed, args.heights)
    variations = [v for v in VARIATIONS if not args.only or v.field in args.only]
    conditions = {("reference", "default"): drop_configs(base, heights, args.seeds)}
    for v in variations:
        for value in v.values:
            cfg = vary(base, v.field, value)
            if cfg != base:
                conditions[(v.field, value)] = drop_configs(cfg, heights, args.seeds)
    every = [c for cfgs in conditions.values() for c in cfgs]
    sweep = run_drops(every, args.out, workers=args.workers, progress=Progress())
    from bed2d.sweep import run_key
    by_key = {run_key(r.config): r for r in sweep.runs}
    options = AnalysisOptions(n_bootstrap=300, **({"depths_in_diameters": tuple(args.depths)} if args.depths else {}))
    rows = []
    for (field, value), cfgs in conditions.items():
        runs = [by_key[run_key(c)] for c in cfgs if run_key(c) in by_key]
        rows.append({"field": field, "value": value, **measure(runs, cfgs[0], options)})
    ref = rows[0]
    for row in rows:
        for q in QUANTITIES:
            if q in row and q in ref:
                row[f"{q}_change"] = row[q] / ref[q] - 1
    write_csv(rows, args.out / "convergence.csv")
    verdict = verdict_markdown(rows, variations, base)
    with atomic_write(args.out / "convergence.md") as fh:
        fh.write(verdict)
    plot(rows, variations, base, args.out / "convergence.png")
    print(verdict)
    print(f"wrote {args.out / 'convergence.csv'}, {args.out / 'convergence.png'}, {args.out / 'convergence.md'}")


def write_csv(rows: list[dict], path: Path) -> None:
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_write(path) as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _row(rows, field, value):
    if value is None:
        return rows[0]
    return next((r for r in rows if r["field"] == field and r["value"] == value), None)


def verdict_markdown(rows: list[dict], variations, base: Config) -> str:
    """Per setting: the change from the default to the finer value, and whether it is within TOLERANCE."""
    ref = rows[0]
    lines = ["# Convergence against the default configuration", "",
             f"Reference (default): {ref['n_ok']} drops. d1/D_b = {ref.get('d1/D_b', float('nan')):.3f} "
             f"[{ref.get('d1/D_b_lo', float('nan')):.3f}, {ref.get('d1/D_b_hi', float('nan')):.3f}], "
             f"(k/m)/(g/D_b) = {ref.get('(k/m)/(g/D_b)', float('nan')):.3f}, "
             f"depth at the fastest impact {ref.get('depth_top/D_b', float('nan')):.3f} D_b, "
             f"t_stop (fast half) {ref.get('t_stop_fast/T_c', float('nan')):.3f} T_c.", "",
             f"Change of each quantity relative to the default, for each setting (tolerance {TOLERANCE:.0%}). "
             "Intervals are 68 %; a change smaller than the reference's own interval is not resolved.", "",
             "| setting | value (default) | n ok | " + " | ".join(QUANTITIES) + " | within tolerance |",
             "|---|---|---|" + "---|" * len(QUANTITIES) + "---|"]
    for v in variations:
        default = current(base, v.field)
        for value in v.values:
            if value == default:
                continue
            r = _row(rows, v.field, value)
            if r is None:
                continue
            changes = [r.get(f"{q}_change", float("nan")) for q in QUANTITIES]
            ok = all(abs(c) < TOLERANCE for c in changes if math.isfinite(c)) and all(map(math.isfinite, changes))
            finer = (value < default) == (v.finer == "smaller")
            lines.append(f"| {v.field} | {value:g} ({default:g}){' finer' if finer else ' coarser'} | "
                         f"{r['n_ok']}/{r['n_drops']} | " + " | ".join(f"{c:+.1%}" for c in changes)
                         + f" | {'yes' if ok else 'NO'} |")
    rel = {q: ((ref.get(f"{q}_hi", np.nan) - ref.get(f"{q}_lo", np.nan)) / 2 / ref.get(q, np.nan)) for q in ("d1/D_b", "(k/m)/(g/D_b)")}
    lines += ["", f"Reference half-widths of the 68 % intervals: d1 {rel['d1/D_b']:.1%}, k/m {rel['(k/m)/(g/D_b)']:.1%}; "
              f"depth at the fastest impact {ref.get('depth_top/D_b_err', np.nan) / ref.get('depth_top/D_b', np.nan):.1%} "
              "(standard error over seeds)."]
    drift = [k for k in ref if k.startswith("cD_b@")]
    lines += ["", "## Depth drift of the drag (c D_b = D_b/d1 from each depth alone)", "",
              "| setting | value | " + " | ".join(k.removeprefix("cD_b@") for k in drift) + " | deep/shallow [95 %] |",
              "|---|---|" + "---|" * (len(drift) + 1)]
    for r in rows:
        lines.append(f"| {r['field']} | {r['value']} | " + " | ".join(f"{r.get(k, float('nan')):.3g}" for k in drift)
                     + f" | {r.get('depth_drift', math.nan):.2f} [{r.get('depth_drift_lo', math.nan):.2f}, "
                     f"{r.get('depth_drift_hi', math.nan):.2f}] |")
    lines += ["", "deep/shallow: mean c of the deeper half of the depths over that of the shallower half "
              "(1 if d1 is the same at every depth), 95 % interval from the per-depth errors."]
    return "\n".join(lines) + "\n"


def plot(rows, variations, base: Config, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ref = rows[0]
    fig, axes = plt.subplots(1, len(QUANTITIES), figsize=(4 * len(QUANTITIES), 4.2), sharey=True)
    for ax, q in zip(axes, QUANTITIES):
        labels, ys, errs = [], [], []
        for v in variations:
            for value in v.values:
                r = ref if value == current(base, v.field) else _row(rows, v.field, value)
                if r is None or q not in r:
                    continue
                if f"{q}_lo" in r:
                    err = [[r[q] - r[f"{q}_lo"]], [r[f"{q}_hi"] - r[q]]]
                else:
                    err = [[r.get(f"{q}_err", 0.0)], [r.get(f"{q}_err", 0.0)]]
                labels.append(f"{v.field.split('.')[-1]}={value:g}")
                ys.append(r[q] / ref[q])
                errs.append(np.array(err).ravel() / ref[q])
        x = np.arange(len(labels))
        ax.errorbar(x, ys, yerr=np.array(errs).T, fmt="o", capsize=3)
        ax.axhspan(1 - TOLERANCE, 1 + TOLERANCE, color="0.85", zorder=0, label=f"±{TOLERANCE:.0%}")
        ax.axhline(1, color="k", lw=0.8)
        ax.set_xticks(x, labels, rotation=70, fontsize=8)
        ax.set_title(q)
    axes[0].set_ylabel("value / default value")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"bed2d convergence: one setting changed at a time (G = {G} m/s^2)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
