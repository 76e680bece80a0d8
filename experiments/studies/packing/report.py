"""The packing study's tables and figure: each preparation's numbers, and the final depth against each bed's
own packing fraction, speed by speed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from scaling.report import _pm
from scaling.study import LAW_PARAMETERS, read_rows

from bed2d.analysis.trends import denser_bed_stops_shallower


def drop_rows(runs_by_setting: dict) -> list[dict]:
    """packing_drops.csv: every drop at rest with its bed's packing under the impact point and coordination."""
    rows = []
    for name, runs in runs_by_setting.items():
        for r in runs:
            d_b, g = r.config.projectile.diameter, r.config.bed.gravity
            rows.append({"preparation": name, "seed": r.config.bed.seed,
                         "packing_fraction": r.bed_stats["packing_fraction"],
                         "coordination": r.bed_stats["coordination"],
                         "v0/V_c": round(r.summary.impact_speed / math.sqrt(g * d_b), 3),
                         "final_depth/D_b": r.summary.final_depth / d_b,
                         "stop_time/T_c": r.summary.stop_time / math.sqrt(d_b / g)})
    return rows


def merged(rows: list[dict], drops: list[dict], earlier: Path, names) -> tuple[list[dict], list[dict]]:
    """rows and drops with ``earlier``'s (a folder's packing.csv and packing_drops.csv) of the preparations in
    ``names`` that these do not hold, loosest first: one arm rerun alone, the others kept."""
    new = {r["preparation"] for r in rows}
    keep = lambda r: r["preparation"] in names and r["preparation"] not in new
    rows = rows + [r for r in read_rows(earlier / "packing.csv") if keep(r)]
    drops = drops + [d for d in read_rows(earlier / "packing_drops.csv") if keep(d)]
    return sorted(rows, key=lambda r: r["packing_fraction"]), drops


def _slope(phi, depth) -> tuple[float, float, float]:
    """d(depth)/d(phi) by least squares, its 95 % half-interval (Student's t), and the mean depth."""
    fit = stats.linregress(phi, depth)
    return fit.slope, stats.t.ppf(0.975, len(phi) - 2) * fit.stderr, float(np.mean(depth))


def depth_slopes(drops: list[dict], order: list[str]) -> list[dict]:
    """``order``: the preparations, loosest first. Per impact speed: the final depth's slope against the beds' own packing over every preparation, and
    over the looser and the denser half of them (a change of slope between the halves would show a
    critical packing), each as [D_b per 0.01 of area fraction] and relative to the mean depth; and
    "within": the slope of the beds about their own preparation's means (does a bed's packing alone
    predict its depth, without its protocol?)."""
    out = []
    halves = {"all": order, "looser half": order[:len(order) // 2], "denser half": order[len(order) // 2:]}
    for v in sorted({d["v0/V_c"] for d in drops}):
        row = {"v0/V_c": v}
        at_v = [d for d in drops if d["v0/V_c"] == v]
        for label, names in halves.items():
            mine = [d for d in at_v if d["preparation"] in names]
            if len(mine) < 4:
                continue
            b, half, mean = _slope([d["packing_fraction"] for d in mine], [d["final_depth/D_b"] for d in mine])
            row.update({f"{label} slope": b / 100, f"{label} slope_ci95": half / 100,
                        f"{label} relative": b / 100 / mean, f"{label} n": len(mine)})
        about = {k: [] for k in ("phi", "depth")}
        for name in order:
            mine = [d for d in at_v if d["preparation"] == name]
            for key, col in (("phi", "packing_fraction"), ("depth", "final_depth/D_b")):
                x = np.array([d[col] for d in mine], dtype=float)
                about[key].extend(x - x.mean())
        if len(about["phi"]) >= len(order) + 2:
            fit = stats.linregress(about["phi"], about["depth"])
            dof = len(about["phi"]) - len(order) - 1   # one mean a preparation, and the slope
            row.update({"within slope": fit.slope / 100,
                        "within slope_ci95": stats.t.ppf(0.975, dof) * fit.stderr * math.sqrt(
                            (len(about["phi"]) - 2) / dof) / 100})
        out.append(row)
    return out


def markdown(rows: list[dict], drops: list[dict], command: str) -> str:
    """packing.md: each preparation's numbers and closed law, the depth's slopes against the packing, row (h)."""
    slopes = depth_slopes(drops, [r["preparation"] for r in sorted(rows, key=lambda r: r["packing_fraction"])])
    lines = [f"Made by `{command}`. Means over bed realizations ± their standard error.", "",
             "| preparation | beds | drops | pile W x H [D_b] | packing under the impact point | coordination | "
             "d/D_b at 7 V_c | t_stop/T_c at 7 V_c | d1/D_b | (k/m)/(g/D_b) | C | kappa | cost [core-min] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['preparation']} | {r['n_beds']} | {r['n_drops']} | {r['width/D_b']:.0f} x "
                     f"{r['fill_depth/D_b']:.1f}{' (deepened)' if r.get('deepened') else ''} | "
                     f"{_pm(r, 'packing_fraction', 4)} | "
                     f"{_pm(r, 'coordination')} | {_pm(r, 'final_depth/D_b')} | {_pm(r, 'stop_time/T_c')} | "
                     f"{_pm(r, 'd1/D_b')} | {_pm(r, '(k/m)/(g/D_b)')} | {_pm(r, 'C')} | {_pm(r, 'kappa')} | "
                     f"{r['wall_time'] / 60:.0f} |")
    lines += ["", "The closed law (paper_entry) of each preparation, ± its jackknife error over beds; closure: "
              "each bed's final depths predicted by the law fitted without it, median and worst; the same "
              "with d1 held at the fixed depths' d1/D_b (the table above):", "",
              "| preparation | " + " | ".join(LAW_PARAMETERS) + " | closure out of sample | d1 held |",
              "|---|" + "---|" * (len(LAW_PARAMETERS) + 2)]
    for r in rows:
        lines.append(f"| {r['preparation']} | " + " | ".join(_pm(r, f"law {c}") for c in LAW_PARAMETERS)
                     + f" | {_closure(r, 'law')} | {_closure(r, 'held-d1')} |")
    lines += ["", "The final depth against each bed's own packing, speed by speed (least squares over the beds; "
              "slope in D_b per 0.01 of area fraction ± its 95 % interval, and relative to the mean depth):", "",
              "| v0/V_c | every preparation | relative | looser half | denser half | within each preparation |",
              "|---|---|---|---|---|---|"]
    for s in slopes:
        cell = lambda k: (f"{s[f'{k} slope']:+.3f} ± {s[f'{k} slope_ci95']:.3f}" if f"{k} slope" in s else "n/a")
        rel = f"{100 * s['all relative']:+.1f} %" if "all relative" in s else "n/a"
        lines.append(f"| {s['v0/V_c']:g} | {cell('all')} | {rel} | {cell('looser half')} | {cell('denser half')} | "
                     f"{cell('within')} |")
    return "\n".join(lines) + "\n" + trend_text(drops)


def _closure(row: dict, law: str) -> str:
    median, worst = (row.get(f"{law} closure_out_of_sample_{k}", math.nan) for k in ("median", "max"))
    return f"{100 * median:.1f} %, {100 * worst:.0f} %"


def trend_text(drops: list[dict], loose: str = "default", dense: str = "pour_friction-0") -> str:
    """`bed2d check --packing`'s row (h) on the study's own beds: the default's pour against the frictionless one."""
    arms = [[(d["seed"], d["v0/V_c"], d["final_depth/D_b"], d["packing_fraction"]) for d in drops
             if d["preparation"] == name] for name in (loose, dense)]
    if not all(arms):
        return ""
    t = denser_bed_stops_shallower(*arms)
    return (f"\nCheck (h) of `bed2d check --packing` on these beds ({dense} against {loose}, the same seeds and "
            f"speeds): {'PASS' if t.passed else 'FAIL'}: {t.measured}.\n")


def figure(rows: list[dict], drops: list[dict], out: Path) -> Path:
    """packing.png: d/D_b against each bed's packing, a colour per speed; the law's terms against packing."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    speeds = sorted({d["v0/V_c"] for d in drops})
    for i, v in enumerate(speeds):
        mine = [d for d in drops if d["v0/V_c"] == v]
        left.plot([d["packing_fraction"] for d in mine], [d["final_depth/D_b"] for d in mine], "o", ms=3,
                  color=plt.cm.viridis(i / max(1, len(speeds) - 1)), label=f"{v:g}")
    left.set_xlabel("area fraction under the impact point"), left.set_ylabel("final depth d / D_b")
    left.legend(title="v0 / V_c", fontsize=7, ncol=2)
    phi = [r["packing_fraction"] for r in rows]
    for key, marker in (("(k/m)/(g/D_b)", "o"), ("law F0/(m g)", "s"), ("law D_b/d1", "^"), ("law entry_speed_ratio", "v")):
        right.errorbar(phi, [r.get(key, math.nan) for r in rows], [r.get(f"{key}_se", 0.0) for r in rows],
                       marker=marker, capsize=3, label=key.removeprefix("law "))
    right.set_xlabel("area fraction under the impact point"), right.legend(fontsize=7)
    fig.tight_layout()
    path = out / "packing.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
