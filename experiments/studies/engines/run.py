"""Box2D against pymunk, and against LAMMPS, on the same beds: drop by drop and term by term.

    python experiments/studies/convergence/drop_solver.py --out DIR --seeds 1 2 3 4 --arms box2d box2d_substeps_16 ...
    python experiments/studies/engines/run.py DIR [--arms box2d ...] [--dem docs/dem_crosscheck.csv]
                                                   [--configuration default] [--csv docs/engines.csv]
                                                   [--depths 0.5 0.75 1 1.25]

DIR is a folder of ``drop_solver.py`` run with Box2D's arms: its ``reference`` holds pymunk's drops, each
arm Box2D's drops onto the very same beds (pymunk's pours). Per impact speed, the final depth, the stop
time and the jump at stoppage of each arm against pymunk's, drop by drop: the mean ratio over beds +- its
standard error. Per arm, the closed law F0 + k|z|, one d1 and an entry loss r fitted on its drops
(``bed2d analyze``'s "paper_entry" form) and its closure out of sample, the joint fixed-depth d1 and k/m,
the mean wall time of a drop [s, one core] and the deepest contact overlap any drop saw [mean grain
diameters]. With --dem, LAMMPS's drops of ``experiments/studies/dem/run.py`` on the same beds (matched by seed and
impact speed) join the table as a ratio to each arm; that file's bed2d rows must be pymunk's drops of
DIR's reference, which is checked and printed (the DEM reads bed2d's beds, so a changed pour or drop
would make its comparison stale).

Writes ``engine_agreement.md`` and its figure ``engine_agreement.png`` (final depth / pymunk's against the
impact speed, per arm, LAMMPS beside) in DIR and, with --csv, every drop of the named arms (engine, arm,
configuration, seed, impact_speed [m/s], final_depth [m], stop_time [s], wall_time [s]) into that CSV,
replacing the rows of the same --configuration and keeping the others.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from bed2d.analysis import AnalysisOptions, analyze
from bed2d.analysis.resampling import standard_error
from bed2d.record import atomic_write, load_runs

CSV_COLUMNS = ("engine", "arm", "configuration", "seed", "impact_speed", "final_depth", "stop_time", "wall_time")
RATIO_FIELDS = ("final_depth", "stop_time", "accel_jump")
LAW_FORM = "paper_entry"


def drops_of(folder: Path) -> dict[tuple[int, float], object]:
    """The finished drops of one arm's sweep store, keyed by (seed, height rounded to 1e-9 m)."""
    runs = [r for r in load_runs(folder) if r.ok]
    return {(r.config.bed.seed, round(r.config.drop.height, 9)): r for r in runs}


def ratios_by_speed(arm: dict, ref: dict, v_c: float) -> list[dict]:
    """Per impact speed: each field's arm / reference ratio over the beds both hold, mean +- SE."""
    speeds = sorted({round(ref[k].summary.impact_speed / v_c, 6) for k in ref})
    rows = []
    for s in speeds:
        keys = [k for k in ref if k in arm and round(ref[k].summary.impact_speed / v_c, 6) == s]
        depth = np.mean([ref[k].summary.final_depth for k in keys])
        row = {"v0/V_c": s, "n_beds": len(keys), "d/D_b reference": float(depth) / ref[keys[0]].summary.diameter}
        for f in RATIO_FIELDS:
            x = np.array([getattr(arm[k].summary, f) / getattr(ref[k].summary, f) for k in keys])
            x = x[np.isfinite(x)]
            row[f] = (float(x.mean()) if len(x) else math.nan, standard_error(x) if len(x) > 1 else math.nan)
        rows.append(row)
    return rows


def law_terms(runs: list, depths=None) -> dict:
    """The closed law's terms and closure, and the joint fixed-depth fit, of one arm's drops."""
    opts = AnalysisOptions(n_bootstrap=200, **({"depths_in_diameters": tuple(depths)} if depths else {}))
    res = analyze(runs, opts, close=True)
    D = res.diameter
    law = res.closure.closures[LAW_FORM]
    p, closure = law.law.parameters(D), law.summary()
    return {"F0/(m g)": p["F0/(m g)"], "(k/m)/(g/D_b)": p["(k/m)/(g/D_b)"], "D_b/d1": p["D_b/d1"],
            "r": p["entry_speed_ratio"], "closure_out_median": closure["final_depth_out_of_sample"]["median"],
            "closure_out_max": closure["final_depth_out_of_sample"]["max"],
            "joint d1/D_b": res.drag_length / D, "joint (k/m)/(g/D_b)": res.k_over_m * D / res.gravity,
            "wall_time_mean": float(np.mean([r.wall_time for r in runs])),
            "peak_overlap/d": max(r.peak_overlap / r.config.bed.grain_diameter for r in runs)}


def dem_drops(path: Path, engine: str = "lammps") -> dict[int, list[dict]]:
    """dem_crosscheck.csv's rows of one engine, by seed."""
    out: dict[int, list[dict]] = {}
    for r in csv.DictReader(path.open()):
        if r["engine"] == engine:
            out.setdefault(int(r["seed"]), []).append(r)
    return out


def dem_row(table: dict[int, list[dict]], run) -> dict | None:
    """The row of the same bed and impact speed (the CSV keeps 6 significant digits), or None."""
    v = run.summary.impact_speed
    return next((r for r in table.get(run.config.bed.seed, []) if abs(float(r["impact_speed"]) - v) <= 1e-5 * v + 1e-9),
                None)


def dem_ratios(arm: dict, dem: dict, v_c: float) -> dict[float, tuple[float, float]]:
    """Per impact speed: LAMMPS's final depth / the arm's, bed by bed, mean +- SE."""
    out: dict[float, list[float]] = {}
    for run in arm.values():
        row = dem_row(dem, run)
        if row is not None:
            out.setdefault(round(run.summary.impact_speed / v_c, 6), []).append(
                float(row["final_depth"]) / run.summary.final_depth)
    return {k: (float(np.mean(v)), standard_error(np.array(v)) if len(v) > 1 else math.nan) for k, v in out.items()}


def reproduces_dem_reference(ref: dict, path: Path) -> tuple[int, float]:
    """How many of the DEM table's bed2d drops DIR's reference holds, and their largest relative difference
    in final depth (the CSV keeps 6 significant digits)."""
    table = dem_drops(path, "bed2d")
    diffs = [abs(float(row["final_depth"]) / r.summary.final_depth - 1)
             for r in ref.values() if (row := dem_row(table, r)) is not None]
    return len(diffs), max(diffs, default=math.nan)


def _pm(x: tuple[float, float]) -> str:
    return f"{x[0]:.3f} +- {x[1]:.3f}" if math.isfinite(x[0]) else "-"


def to_markdown(arms: list[str], speed_rows: dict, terms: dict, dem: dict, checked) -> str:
    lines = ["# Box2D against pymunk on the same beds", "",
             "Ratios arm / pymunk drop by drop, mean +- standard error over beds; LAMMPS / arm likewise.", ""]
    if checked is not None:
        lines += [f"The DEM table's bed2d drops found in the reference: {checked[0]}, largest relative "
                  f"difference in final depth {checked[1]:.1e}.", ""]
    for arm in arms:
        head = "| v0/V_c | beds | d/D_b pymunk | final depth | stop time | jump at stop |"
        head += " LAMMPS / arm |" if dem.get(arm) else ""
        lines += [f"## {arm}", "", head, "|" + "---|" * (head.count("|") - 1)]
        for r in speed_rows[arm]:
            line = (f"| {r['v0/V_c']:g} | {r['n_beds']} | {r['d/D_b reference']:.3f} | {_pm(r['final_depth'])} | "
                    f"{_pm(r['stop_time'])} | {_pm(r['accel_jump'])} |")
            if dem.get(arm):
                line += f" {_pm(dem[arm].get(r['v0/V_c'], (math.nan, math.nan)))} |"
            lines.append(line)
        lines.append("")
    keys = list(next(iter(terms.values())))
    lines += ["## The closed law and the fixed-depth fit, per arm", "",
              "| arm | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for arm, t in terms.items():
        lines.append(f"| {arm} | " + " | ".join(f"{t[k]:.3g}" for k in keys) + " |")
    return "\n".join(lines) + "\n"


def plot(path: Path, speed_rows: dict, dem: dict) -> None:
    """Final depth of each arm / pymunk's against the impact speed (+- SE over beds), LAMMPS / pymunk beside."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for arm, rows in speed_rows.items():
        if arm != "reference":
            x = np.array([r["v0/V_c"] for r in rows])
            y, e = np.array([r["final_depth"] for r in rows]).T
            ax.errorbar(x, y, e, marker="o", ms=3, capsize=2, label=arm)
    if dem.get("reference"):
        x = sorted(dem["reference"])
        y, e = np.array([dem["reference"][k] for k in x]).T
        ax.errorbar(x, y, e, marker="s", color="k", ls="--", capsize=2, label="LAMMPS")
    ax.axhline(1, color="grey", lw=0.8)
    ax.axhspan(0.95, 1.05, color="grey", alpha=0.15)
    ax.set(xlabel="impact speed v0 / sqrt(g D_b)", ylabel="final depth / pymunk's (same bed)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(path: Path, configuration: str, arms: dict[str, dict]) -> None:
    kept = []
    if path.exists():
        kept = [r for r in csv.DictReader(path.open()) if r["configuration"] != configuration]
    new = [{"engine": run.config.solver.engine, "arm": arm, "configuration": configuration,
            "seed": run.config.bed.seed, "impact_speed": f"{run.summary.impact_speed:.6g}",
            "final_depth": f"{run.summary.final_depth:.6g}", "stop_time": f"{run.summary.stop_time:.6g}",
            "wall_time": f"{run.wall_time:.4g}"}
           for arm, drops in arms.items() for _, run in sorted(drops.items())]
    with atomic_write(path) as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(kept + new)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="a drop_solver.py --out folder with Box2D's arms")
    ap.add_argument("--arms", nargs="+", help="the arms to compare (default: every arm folder but 'reference')")
    ap.add_argument("--dem", type=Path, help="dem_crosscheck.csv with LAMMPS's drops on the same beds")
    ap.add_argument("--configuration", default="default", help="the configuration's name in --csv")
    ap.add_argument("--csv", type=Path, help="write every drop of the reference and the arms here")
    ap.add_argument("--depths", type=float, nargs="+", metavar="Z/D_b",
                    help="fixed depths of the joint fit in projectile diameters (default: the analysis default)")
    args = ap.parse_args()
    if not (args.folder / "reference").is_dir():
        ap.error(f"folder: {args.folder} holds no 'reference' arm (run drop_solver.py --out {args.folder} first)")
    arms = args.arms or sorted(p.name for p in args.folder.iterdir()
                               if p.is_dir() and p.name not in ("reference", "beds") and (p / "runs.csv").exists())
    missing = [a for a in arms if not (args.folder / a / "runs.csv").exists()]
    if missing:
        ap.error(f"--arms: no drops of {', '.join(missing)} in {args.folder}")
    ref = drops_of(args.folder / "reference")
    every = {"reference": ref} | {a: drops_of(args.folder / a) for a in arms}
    any_run = next(iter(ref.values()))
    v_c = math.sqrt(any_run.config.bed.gravity * any_run.config.projectile.diameter)
    shown = (["reference"] if args.dem else []) + arms  # pymunk against itself only beside the DEM
    speed_rows = {a: ratios_by_speed(every[a], ref, v_c) for a in shown}
    terms = {a: law_terms(list(d.values()), args.depths) for a, d in every.items()}
    dem, checked = {}, None
    if args.dem:
        table = dem_drops(args.dem)
        dem = {a: dem_ratios(every[a], table, v_c) for a in shown}
        checked = reproduces_dem_reference(ref, args.dem)
    text = to_markdown(shown, speed_rows, terms, dem, checked)
    with atomic_write(args.folder / "engine_agreement.md") as fh:
        fh.write(text)
    print(text)
    plot(args.folder / "engine_agreement.png", speed_rows, dem)
    if args.csv:
        write_csv(args.csv, args.configuration, every)
        print(f"wrote {args.csv} ({args.configuration}) and {args.folder / 'engine_agreement.md'}")

if __name__ == "__main__":
    main()
