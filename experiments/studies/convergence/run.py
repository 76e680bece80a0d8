"""Convergence of the force-law numbers against the numerical and container settings.

    python experiments/studies/convergence/run.py [--out experiments/output/convergence] [--seeds 1 2 3] [--heights 8]

One setting at a time is changed from the default configuration (time step,
solver iterations, collision slop, container width, fill depth, grains per
projectile diameter) and the same drops are run: seeds x impact speeds
0..7 sqrt(g D_b). The bed twice as deep drops with 120 solver iterations, not
60: a pile twice as deep needs them (docs/validation.md, section 1). For each setting
it reports final depth at the fastest impact, stop time of the fast half,
d1, k/m and the per-depth v^2 coefficients, and the change against the
default. The error bars come from
the realizations: d1 and k/m as pooled ratios to the default with 95 %
intervals from resampling whole realizations (the same picks where the two
share beds, as the iteration arms do; each its own otherwise), the depth as
a standard error over seeds. `--only FIELD[=VALUE]` runs some settings only,
so more seeds can go where they matter::

    python experiments/studies/convergence/run.py --seeds $(seq 1 32) --only bed.width=0.512 bed.fill_depth

Writes ``convergence.csv``, ``convergence.png`` and ``convergence.md`` (the
verdict: which settings change the results by less than 5 %) in --out.
Finished drops are kept, so running it again only adds what is missing.
In an 8 D_b box the default arguments take about 50 minutes on 2 cores (6
minutes for the 24 beds, 41 for 269 drops); in the 16 D_b default box a drop
costs 3-4 times as much, and in the 32 D_b arm 3 times that again.
With 3 realizations per setting the d1 and k/m columns cannot resolve 5 %:
the paired study on 32 realizations (experiments/studies/convergence/drop_solver.py,
docs/validation.md, section 10) is the evidence for the solver settings.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bed2d.analysis import MIN_REALIZATIONS, AnalysisOptions, analyze, pooled_ratios
from bed2d.analysis.resampling import standard_error
from bed2d.sim.bed import settling_fields
from bed2d.progress import Progress
from bed2d.record import atomic_write
from bed2d.spec import G, Config
from bed2d.spec_toml import load_config
from bed2d.execution.sweep import drop_configs, heights_for_speeds, run_drops, run_key

TOLERANCE = 0.05
"""A setting is converged when the finer value changes every quantity by less than this (relative)."""


@dataclass(frozen=True)
class Variation:
    """One setting changed from the default: ``field`` is "section.name", or "grains_per_diameter"."""

    field: str
    values: tuple
    finer: str  # which way is "more accurate": "smaller" or "larger"
    also: tuple[tuple[str, object], ...] = ()  # (field, value) set with every value but the default's

    def configure(self, base: Config, value) -> Config:
        """The configuration of one value: the base with ``field`` (and, off the default, ``also``) set."""
        if value == current(base, self.field):
            return base
        cfg = vary(base, self.field, value)
        for field, x in self.also:
            cfg = vary(cfg, field, x)
        return cfg

    def label(self, value) -> str:
        extra = [f"{f.split('.')[-1]}={x:g}" for f, x in self.also]
        return f"{self.field.split('.')[-1]}={value:g}" + (f" ({', '.join(extra)})" if extra else "")


VARIATIONS = (
    Variation("solver.dt", (2e-4, 1e-4, 5e-5, 2.5e-5), "smaller"),
    Variation("solver.iterations", (15, 30, 60, 120), "larger"),  # the drop phase's; settling keeps settle_iterations
    Variation("solver.collision_slop", (0.01, 0.005), "smaller"),
    Variation("bed.width", (0.128, 0.192, 0.256, 0.512), "larger"),
    # twice as deep needs twice the drop iterations: at 60 its d1 and k/m are those of an unconverged solver
    # (docs/validation.md, section 1: D_b/d1 1.37 times the default's at 60, 1.02 at 120)
    Variation("bed.fill_depth", (0.072, 0.144), "larger", also=(("solver.iterations", 120),)),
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


def shares_beds(a: Config, b: Config) -> bool:
    """Whether a and b drop on the same settled beds (seed for seed): only the drop phase differs."""
    return (dataclasses.replace(a.bed, seed=0) == dataclasses.replace(b.bed, seed=0)
            and settling_fields(a.solver) == settling_fields(b.solver))


def measure(runs, base: Config, options: AnalysisOptions) -> tuple[dict, object]:
    """The quantities compared between settings, with their error bars; and the analysis (None if too few)."""
    D = base.projectile.diameter
    ok = [r for r in runs if r.ok]
    row = {"n_drops": len(runs), "n_ok": len(ok), "n_realizations": len({r.config.bed.seed for r in ok})}
    if len(ok) < 3:
        return row, None
    res = analyze(ok, options)
    j = res.to_json()
    top = max(r.config.drop.height for r in ok)
    depths = np.array([r.summary.final_depth for r in ok if r.config.drop.height == top]) / D
    row.update({
        "depth_top/D_b": float(depths.mean()),
        "depth_top/D_b_err": standard_error(depths),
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
    return row, res


def ratios_to_reference(res, ref, paired: bool) -> dict:
    """d1 and k/m over the reference's, pooled, 95 % from resampling realizations (empty below 3 of them)."""
    if min(len({d.seed for d in x.drops}) for x in (res, ref)) < MIN_REALIZATIONS:
        return {}
    r = pooled_ratios(res, ref, paired, n_resamples=N_RESAMPLES)
    c, (c_lo, c_hi) = r["D_b/d1_pooled_ratio"], r["D_b/d1_pooled_ratio_ci95"]
    k, (k_lo, k_hi) = r["(k/m)/(g/D_b)_pooled_ratio"], r["(k/m)/(g/D_b)_pooled_ratio_ci95"]
    return {"paired": paired, "d1/D_b_ratio": 1 / c, "d1/D_b_ratio_lo": 1 / c_hi,
            "d1/D_b_ratio_hi": 1 / c_lo if c_lo > 0 else math.inf,
            "(k/m)/(g/D_b)_ratio": k, "(k/m)/(g/D_b)_ratio_lo": k_lo, "(k/m)/(g/D_b)_ratio_hi": k_hi}


QUANTITIES = ("depth_top/D_b", "t_stop_fast/T_c", "d1/D_b", "(k/m)/(g/D_b)")
FITTED = ("d1/D_b", "(k/m)/(g/D_b)")
N_RESAMPLES = 1000


def parse_only(items) -> dict[str, tuple | None]:
    """``--only`` items, FIELD or FIELD=VALUE: the values to run of each field (None: all of VARIATIONS')."""
    known = {v.field: v for v in VARIATIONS}
    only: dict[str, tuple | None] = {}
    for item in items:
        field, sep, value = item.partition("=")
        if field not in known:
            raise ValueError(f"--only {item}: unknown field (known: {', '.join(known)})")
        if not sep:
            only[field] = None
            continue
        try:
            x = type(known[field].values[0])(value)
        except ValueError:
            raise ValueError(f"--only {item}: the value must be a number") from None
        if x not in known[field].values:
            raise ValueError(f"--only {item}: not one of the values studied ({', '.join(map(str, known[field].values))})")
        if only.get(field, ()) is not None:
            only[field] = (*only.get(field, ()), x)
    return only


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/output/convergence"))
    ap.add_argument("--config", help="TOML configuration (default: the embedded one)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--heights", type=int, default=8)
    ap.add_argument("--max-speed", type=float, default=7.0, help="in units of sqrt(g D_b)")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--only", nargs="+", metavar="FIELD[=VALUE]", help="vary only these fields (or values)")
    ap.add_argument("--depths", type=float, nargs="+", help="fixed depths of the fits / D_b (default: the analysis's)")
    args = ap.parse_args()
    try:
        only = parse_only(args.only or [])
    except ValueError as exc:
        ap.error(str(exc))
    base = load_config(args.config)
    heights = heights_for_speeds(base.projectile.diameter, args.max_speed, args.heights, base.bed.gravity)
    variations = [v if only.get(v.field) is None else dataclasses.replace(v, values=only[v.field])
                  for v in VARIATIONS if not only or v.field in only]
    conditions = {("reference", "default"): drop_configs(base, heights, args.seeds)}
    also = {}
    for v in variations:
        for value in v.values:
            cfg = v.configure(base, value)
            if cfg != base:
                conditions[(v.field, value)] = drop_configs(cfg, heights, args.seeds)
                also[(v.field, value)] = ", ".join(f"{f}={x:g}" for f, x in v.also)
    every = [c for cfgs in conditions.values() for c in cfgs]
    sweep = run_drops(every, args.out, workers=args.workers, progress=Progress())
    by_key = {run_key(r.config): r for r in sweep.runs}
    options = AnalysisOptions(n_bootstrap=300, **({"depths_in_diameters": tuple(args.depths)} if args.depths else {}))
    rows, results = [], []
    for (field, value), cfgs in conditions.items():
        runs = [by_key[run_key(c)] for c in cfgs if run_key(c) in by_key]
        row, res = measure(runs, cfgs[0], options)
        rows.append({"field": field, "value": value, "also": also.get((field, value), ""), **row})
        results.append(res)
    ref = rows[0]
    for row, res, cfgs in zip(rows[1:], results[1:], list(conditions.values())[1:]):
        if res is not None and results[0] is not None:
            row.update(ratios_to_reference(res, results[0], shares_beds(cfgs[0], base)))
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
            lines.append(f"| {v.field} | {value:g} ({default:g}){' finer' if finer else ' coarser'}"
                         f"{_with_also(r)} | "
                         f"{r['n_ok']}/{r['n_drops']} | " + " | ".join(f"{c:+.1%}" for c in changes)
                         + f" | {'yes' if ok else 'NO'} |")
    rel = {q: ((ref.get(f"{q}_hi", np.nan) - ref.get(f"{q}_lo", np.nan)) / 2 / ref.get(q, np.nan)) for q in ("d1/D_b", "(k/m)/(g/D_b)")}
    lines += ["", f"Reference half-widths of the 68 % intervals: d1 {rel['d1/D_b']:.1%}, k/m {rel['(k/m)/(g/D_b)']:.1%}; "
              f"depth at the fastest impact {ref.get('depth_top/D_b_err', np.nan) / ref.get('depth_top/D_b', np.nan):.1%} "
              "(standard error over seeds)."]
    lines += ["", "## d1 and k/m against the default, 95 % from resampling realizations", "",
              "Pooled fits; paired (the same picks of seeds in both) where the setting drops on the default's "
              "beds. 'within 5 %': the interval lies inside ±5 %; 'changes': it excludes 1.", "",
              "| setting | value | realizations | paired | d1 ratio [95 %] | k/m ratio [95 %] | verdict |",
              "|---|---|---|---|---|---|---|"]
    for r in rows[1:]:
        if "d1/D_b_ratio" not in r:
            continue
        verdicts = [ratio_verdict(r[f"{q}_ratio_lo"], r[f"{q}_ratio_hi"]) for q in FITTED]
        lines.append(f"| {r['field']} | {r['value']:g}{_with_also(r)} | "
                     f"{r['n_realizations']} / {ref['n_realizations']} | "
                     f"{'yes' if r['paired'] else 'no'} | "
                     + " | ".join(f"{r[f'{q}_ratio']:.2f} [{r[f'{q}_ratio_lo']:.2f}, {r[f'{q}_ratio_hi']:.2f}]"
                                  for q in FITTED) + f" | d1 {verdicts[0]}, k/m {verdicts[1]} |")
    drift = [k for k in ref if k.startswith("cD_b@")]
    lines += ["", "## Depth drift of the drag (c D_b = D_b/d1 from each depth alone)", "",
              "| setting | value | " + " | ".join(k.removeprefix("cD_b@") for k in drift) + " | deep/shallow [95 %] |",
              "|---|---|" + "---|" * (len(drift) + 1)]
    for r in rows:
        lines.append(f"| {r['field']} | {r['value']}{_with_also(r)} | "
                     + " | ".join(f"{r.get(k, float('nan')):.3g}" for k in drift)
                     + f" | {r.get('depth_drift', math.nan):.2f} [{r.get('depth_drift_lo', math.nan):.2f}, "
                     f"{r.get('depth_drift_hi', math.nan):.2f}] |")
    lines += ["", "deep/shallow: mean c of the deeper half of the depths over that of the shallower half "
              "(1 if d1 is the same at every depth), 95 % interval from the per-depth errors."]
    return "\n".join(lines) + "\n"


def _with_also(row: dict) -> str:
    """The " with solver.iterations=120" of a row whose setting changes more than its own field, else ""."""
    return f" with {row['also']}" if row["also"] else ""


def ratio_verdict(lo: float, hi: float) -> str:
    if 1 - TOLERANCE <= lo and hi <= 1 + TOLERANCE:
        return "within 5 %"
    return "changes" if lo > 1 or hi < 1 else "not resolved"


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
                labels.append(v.label(value) if r is not ref else f"{v.field.split('.')[-1]}={value:g}")
                if r is ref:
                    ys.append(1.0)
                    errs.append(np.zeros(2))
                elif f"{q}_ratio" in r:  # 95 % from resampling realizations
                    ys.append(r[f"{q}_ratio"])
                    errs.append(np.array([r[f"{q}_ratio"] - r[f"{q}_ratio_lo"], r[f"{q}_ratio_hi"] - r[f"{q}_ratio"]]))
                else:  # standard error over seeds, or with fewer than 3 seeds the drop bootstrap's 68 %
                    err = ([r[q] - r[f"{q}_lo"], r[f"{q}_hi"] - r[q]] if f"{q}_lo" in r
                           else [r.get(f"{q}_err", 0.0)] * 2)
                    ys.append(r[q] / ref[q])
                    errs.append(np.array(err) / ref[q])
        x = np.arange(len(labels))
        ax.errorbar(x, ys, yerr=np.array(errs).T, fmt="o", capsize=3)
        ax.axhspan(1 - TOLERANCE, 1 + TOLERANCE, color="0.85", zorder=0, label=f"±{TOLERANCE:.0%}")
        ax.axhline(1, color="k", lw=0.8)
        ax.set_xticks(x, labels, rotation=70, fontsize=8)
        ax.set_title(q)
    axes[0].set_ylabel("value / default value")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"bed2d convergence: one setting changed at a time (G = {G} m/s^2). Error bars: d1 and k/m "
                 "95 % from resampling realizations (3 or more), else the drops' 68 %; depth and t_stop standard errors",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
