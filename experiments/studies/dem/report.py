"""The side-by-side of the two engines: tables, the fitted laws term by term, and the figure."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from bed2d.analysis.drops import experiment_of
from bed2d.analysis.resampling import standard_error
from bed2d.record import Run, atomic_write, load_runs
from bed2d.spec import Config

from .soft_sphere import BOX2D, ENGINE, box2d_config, folder_label

TABLE_COLUMNS = ("engine", "seed", "impact_speed", "status", "final_depth", "stop_time", "peak_decel", "wall_time")
BED_COLUMNS = ("engine", "seed", "n_grains", "area_fraction", "coordination", "settle_time")
LINES = {"bed2d": "-", ENGINE: "--", BOX2D: ":"}


def engine_runs(out: Path, base: Config) -> dict[str, list[Run]]:
    """The runs of ``base``'s configuration below ``out``, by engine label (bed2d, lammps,
    lammps_stiffness_X): folders of another configuration (another --set, --quick) are left out."""
    found = {}
    for folder in sorted(p for p in out.iterdir() if p.is_dir()):
        label = folder_label(folder.name)
        if label is None:
            continue
        try:
            runs = load_runs(folder)
        except FileNotFoundError:
            continue
        mine = box2d_config(base) if label == BOX2D else base
        if runs and experiment_of(runs[0].config) == experiment_of(mine):
            found.setdefault(label, []).extend(runs)
    return found


def table_rows(found: dict[str, list[Run]]) -> tuple[list[dict], list[dict]]:
    """Rows of dem_crosscheck.csv (one a drop, with its status) and of dem_beds.csv (one a bed)."""
    rows, beds = [], {}
    for engine, runs in found.items():
        for run in runs:
            s = run.summary
            rows.append({"engine": engine, "seed": run.config.bed.seed, "impact_speed": s.impact_speed,
                         "status": run.status, "final_depth": s.final_depth, "stop_time": s.stop_time,
                         "peak_decel": s.peak_decel, "wall_time": run.wall_time})
            stats = run.bed_stats
            beds[(engine, run.config.bed.seed)] = {
                "engine": engine, "seed": run.config.bed.seed, "n_grains": stats["n_grains"],
                "area_fraction": stats["area_fraction"], "coordination": stats.get("coordination", float("nan")),
                "settle_time": stats["settle_time"]}
    rows.sort(key=lambda r: (r["engine"], r["seed"], r["impact_speed"]))
    return rows, sorted(beds.values(), key=lambda b: (b["engine"], b["seed"]))


def write_csv(path: Path, columns, rows) -> None:
    with atomic_write(path) as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


def same_speed(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-6)


def mean_se(x) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return (float(x.mean()) if len(x) else float("nan")), standard_error(x)


def pm(m: float, se: float, digits: int = 3) -> str:
    """``m +- se``, or ``m`` alone where one realization gives no error."""
    return f"{m:.{digits}f} +- {se:.{digits}f}" if math.isfinite(se) else f"{m:.{digits}f}"


def paired_ratio(rows: list[dict], engine: str, column: str, speed: float,
                 reference: str = "bed2d") -> tuple[float, float, int]:
    """Mean and standard error over beds of engine/reference for ``column`` at one speed, on the same beds."""
    def by_seed(name):
        return {r["seed"]: r[column] for r in rows if r["engine"] == name and same_speed(r["impact_speed"], speed)}
    ours, theirs = by_seed(reference), by_seed(engine)
    ratios = [theirs[s] / ours[s] for s in sorted(set(ours) & set(theirs))]
    m, se = mean_se(ratios)
    return m, se, len(ratios)


def summary_table(rows: list[dict], beds: list[dict], diameter: float, gravity: float) -> str:
    """dem_crosscheck.md: per speed and engine, the mean over beds with its standard error, and the
    ratio to bed2d on the same beds."""
    vc, tc = math.sqrt(gravity * diameter), math.sqrt(diameter / gravity)
    engines = sorted({r["engine"] for r in rows}, key=lambda e: (e != "bed2d", e))
    speeds = sorted({round(r["impact_speed"], 9) for r in rows})
    lines = ["# The same drops in bed2d and in LAMMPS", "",
             "Means over bed realizations +- their standard error; ratio: engine / bed2d on the same beds.", "",
             "| v0/V_c | engine | beds | d/D_b | ratio | t_stop/T_c | ratio | peak/g | ratio | wall [s] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v in speeds:
        for e in engines:
            sel = [r for r in rows if r["engine"] == e and same_speed(r["impact_speed"], v)]
            if not sel:
                continue
            cells = [f"{v / vc:.2f}", e, str(len(sel))]
            for col, scale in (("final_depth", diameter), ("stop_time", tc), ("peak_decel", gravity)):
                m, se = mean_se([r[col] / scale for r in sel])
                cells.append(pm(m, se))
                if e == "bed2d":
                    cells.append("")
                else:
                    rm, rse, _ = paired_ratio(rows, e, col, v)
                    cells.append(pm(rm, rse))
            cells.append(f"{mean_se([r['wall_time'] for r in sel])[0]:.0f}")
            lines.append("| " + " | ".join(cells) + " |")
    variants = [e for e in engines if e.startswith(ENGINE + "_")]
    if variants and ENGINE in engines:
        lines += ["", f"Soft-model variants against {ENGINE} (the default soft model), final depth, on the same beds:",
                  "", "| v0/V_c | " + " | ".join(variants) + " |", "|---|" + "---|" * len(variants)]
        for v in speeds:
            cells = []
            for e in variants:
                rm, rse, n = paired_ratio(rows, e, "final_depth", v, reference=ENGINE)
                cells.append(f"{pm(rm, rse)} ({n} beds)" if n else "")
            if any(cells):
                lines.append(f"| {v / vc:.2f} | " + " | ".join(cells) + " |")
    lines += ["", "| engine | beds | bulk area fraction | coordination number |", "|---|---|---|---|"]
    for e in engines:
        sel = [b for b in beds if b["engine"] == e]
        phi, phi_se = mean_se([b["area_fraction"] for b in sel])
        z, z_se = mean_se([b["coordination"] for b in sel])
        lines.append(f"| {e} | {len(sel)} | {pm(phi, phi_se, 4)} | {pm(z, z_se)} |")
    return "\n".join(lines) + "\n"


def law_terms(found: dict[str, list[Run]]) -> str:
    """The closed laws of both engines, term by term (bed2d.analysis.closure's parametric forms)."""
    from bed2d.analysis import AnalysisError, analyze
    from bed2d.analysis.closure import compare_laws
    lines = ["", "## The fitted laws, term by term", "",
             "| engine | d1/D_b (joint fit) | (k/m)/(g/D_b) | law | F0/(m g) | (k/m)/(g/D_b) | D_b/d1 | r | "
             "depth error median, max: leaving one bed out (in sample) |", "|---|---|---|---|---|---|---|---|---|"]
    for engine, runs in found.items():
        try:
            res = analyze(runs)
        except AnalysisError as exc:  # too few drops for the decomposition: say so in the table
            lines.append(f"| {engine} | {exc} |")
            continue
        laws = compare_laws(res.drops)
        d = res.diameter
        for name in ("paper", "paper_entry"):
            c = laws.closures[name]
            p, sm = c.law.parameters(d), c.summary()
            st, so = sm["final_depth_in_sample"], sm["final_depth_out_of_sample"]
            lines.append(f"| {engine} | {res.drag_length / d:.2f} | {res.k_over_m * d / res.gravity:.2f} | {name} | "
                         f"{p.get('F0/(m g)', 0.0):.2f} | {p['(k/m)/(g/D_b)']:.2f} | {p['D_b/d1']:.3f} | "
                         f"{p['entry_speed_ratio']:.2f} | {100 * so['median']:.1f} %, {100 * so['max']:.1f} % "
                         f"({100 * st['median']:.1f} %, {100 * st['max']:.1f} %) |")
    return "\n".join(lines) + "\n"


def figure(found: dict[str, list[Run]], path: Path) -> None:
    """Final depth, stop time and peak deceleration against impact speed; z(t) at each speed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    for k, (engine, runs) in enumerate(found.items()):
        d = runs[0].config.projectile.diameter
        g = runs[0].config.bed.gravity
        vc, tc = math.sqrt(g * d), math.sqrt(d / g)
        speeds = sorted({round(r.summary.impact_speed, 9) for r in runs})
        for ax, (col, scale, label) in zip(axes.flat, (("final_depth", d, "d / D_b"),
                                                       ("stop_time", tc, "t_stop / sqrt(D_b/g)"),
                                                       ("peak_decel", g, "peak deceleration / g"))):
            stats = [mean_se([getattr(r.summary, col) / scale for r in runs
                              if same_speed(r.summary.impact_speed, v)]) for v in speeds]
            ax.errorbar(np.array(speeds) / vc, [m for m, _ in stats], [se for _, se in stats], marker="os^"[k % 3],
                        capsize=3, label=engine)
            ax.set_xlabel("v0 / sqrt(g D_b)")
            ax.set_ylabel(label)
        if engine not in ("bed2d", ENGINE, BOX2D):
            continue  # z(t) of the three engines' defaults only: variants would hide them
        ax = axes[1, 1]
        for j, v in enumerate(speeds):
            sel = [r.trajectory for r in runs if same_speed(r.summary.impact_speed, v)]
            t = np.linspace(0, max(tr.t[-1] for tr in sel), 400)
            z = np.mean([np.interp(t, tr.t, tr.z, left=0.0) for tr in sel], axis=0)
            ax.plot(t / tc, z / d, color=f"C{j}", ls=LINES[engine],
                    label=(f"{v / vc:.0f} V_c" if engine == "bed2d" else None))
        ax.plot([], [], "k" + LINES[engine], label=engine)
        ax.set_xlabel("t / sqrt(D_b/g)")
        ax.set_ylabel("z / D_b (mean over beds)")
    for ax in axes.flat:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def at_rest(found: dict[str, list[Run]]) -> tuple[dict[str, list[Run]], list[str]]:
    """The runs that came to rest, by engine, and a line for each that did not (left out of every comparison)."""
    kept = {e: [r for r in runs if r.ok] for e, runs in found.items()}
    left = [f"{e} seed {r.config.bed.seed} v0 = {r.summary.impact_speed:.3g} m/s: {r.status}"
            for e, runs in found.items() for r in runs if not r.ok]
    return {e: runs for e, runs in kept.items() if runs}, left


def write_tables(out: Path, base: Config) -> None:
    """dem_crosscheck.csv and dem_beds.csv (every run of ``base``'s configuration below ``out``),
    dem_crosscheck.md and dem_crosscheck.png (the runs that came to rest)."""
    found = engine_runs(out, base)
    if not found:
        return
    rows, beds = table_rows(found)
    write_csv(out / "dem_crosscheck.csv", TABLE_COLUMNS, rows)
    write_csv(out / "dem_beds.csv", BED_COLUMNS, beds)
    found, left_out = at_rest(found)
    rows = [r for r in rows if r["status"] == "ok"]
    first = next(iter(found.values()))[0].config if found else base
    text = summary_table(rows, beds, first.projectile.diameter, first.bed.gravity)
    text += (f"\n{len(left_out)} run(s) never came to rest and are left out of every mean, ratio and law "
             "above (their rows in dem_crosscheck.csv say so):\n\n" + "".join(f"* {x}\n" for x in left_out)
             if left_out else "\nEvery run came to rest.\n")
    text += law_terms(found)
    with atomic_write(out / "dem_crosscheck.md") as fh:
        fh.write(text)
    if found:
        figure(found, out / "dem_crosscheck.png")
    print(text)
    print(f"wrote {out / 'dem_crosscheck.csv'}, dem_beds.csv, dem_crosscheck.md and dem_crosscheck.png")
