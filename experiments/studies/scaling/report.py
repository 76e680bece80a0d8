"""The scaling study's tables and figures: per-setting numbers, exponents beside the 3D claims, log-log
plots and the collapse of the final depths."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bed2d.record import atomic_write
from .study import (CONTROLS, FLOOR_CLEARANCE_IN_DB, LAW_PARAMETERS, MAX_DEEPENINGS, UEHARA, collapse_points,
                    collapse_scatter, two_d_depth_exponents)


def _pm(row: dict, key: str, digits: int = 3) -> str:
    v, se = row.get(key, math.nan), row.get(f"{key}_se", math.nan)
    if not isinstance(v, float) or not math.isfinite(v):
        return "n/a"
    return f"{v:.{digits}g} ± {se:.2g}" if isinstance(se, float) and math.isfinite(se) else f"{v:.{digits}g}"


def markdown(rows: list[dict], fits: list[dict], runs_by_setting: dict, command: str) -> str:
    """scaling.md: every setting, every exponent with its 95 % interval and the drops behind it, and how
    well the depth scalings collapse the drops."""
    lines = ["# 2D scaling of the force law", "", f"Made by `{command}`.", "",
             "Errors are standard errors over bed realizations; exponents are weighted log-log fits with "
             "95 % intervals: Student's t on beds - 1 degrees of freedom while the settings lie about the line "
             "within their errors, else on settings - 2 with the errors scaled to the scatter.", "",
             "| setting | drops | beds | box W x H [D_b] | d1/D_b | (k/m)/(g/D_b) | C | kappa | d/D_b at top speed | "
             "t_stop/T_c | beta | floor clearance [D_b] | cost [core-min] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        flag = "" if r.get("floor_clearance/D_b", 0) >= FLOOR_CLEARANCE_IN_DB else f" (under {FLOOR_CLEARANCE_IN_DB:g})"
        if r.get("deepening_limit"):
            flag += f" (still too shallow after {MAX_DEEPENINGS} deepenings)"
        lines.append(f"| {CONTROLS[r['control']].symbol} = {r['value']:g} | {r['n_drops']} | {r['n_beds']} | "
                     f"{r['width/D_b']:.0f} x {r['fill_depth/D_b']:.1f} | {_pm(r, 'd1/D_b')} | "
                     f"{_pm(r, '(k/m)/(g/D_b)')} | {_pm(r, 'C')} | {_pm(r, 'kappa')} | {_pm(r, 'final_depth/D_b')} | "
                     f"{_pm(r, 'stop_time/T_c')} | {_pm(r, 'beta', 2)} | "
                     f"{r.get('floor_clearance/D_b', math.nan):.2f}{flag} | {r['wall_time'] / 60:.1f}"
                     + (f" (deepened {r['deepened']}x)" if r.get("deepened") else "") + " |")
    own = [r for r in rows if (r["control"], r["value"]) in distinct(runs_by_setting)]
    lines += ["", f"{sum(r['n_drops'] for r in own)} drops in {len(own)} configurations (one that several controls "
              f"hold, such as the base, counts once), {sum(r['wall_time'] for r in own) / 3600:.1f} core-hours of "
              "drops (the drops' own wall times, settling not counted); floor clearance: the pile's depth less the "
              "deepest point any drop reached, failed drops included.",
              "", "| control | quantity | 2D exponent [95 %] | settings | drops | 3D | 3D claim |",
              "|---|---|---|---|---|---|---|"]
    for f in fits:
        exp = (f"{f['exponent']:.2f} [{f['ci95_low']:.2f}, {f['ci95_high']:.2f}]" if math.isfinite(f["exponent"])
               else "n/a")
        three = f"{f['3d_exponent']:g}" if math.isfinite(f["3d_exponent"]) else ""
        lines.append(f"| {f['control']} | {f['quantity']} | {exp} | {f['settings']} | {f['drops']} | {three} | "
                     f"{f['3d_claim']} |")
    return "\n".join(lines) + "\n" + closed_law_text(rows) + collapse_text(rows, fits, runs_by_setting)


def closed_law_text(rows: list[dict]) -> str:
    """The closed law (F = F0 + k|z|, constant drag, entry speed ratio) of each setting, fitted on all its drops
    at once, ± the jackknife standard error over bed realizations, and its out-of-sample closure."""
    lines = ["", "The closed law of each setting (`bed2d analyze`'s paper_entry form, fitted on all its drops "
             "at once, ± the jackknife standard error over bed realizations; closure: |predicted / measured - 1| "
             "of the final depth, each bed predicted by the law fitted without it, median and worst):", "",
             "| setting | " + " | ".join(LAW_PARAMETERS) + " | closure out of sample |",
             "|---|" + "---|" * (len(LAW_PARAMETERS) + 1)]
    for r in rows:
        cells = [_pm(r, f"law {c}") for c in LAW_PARAMETERS]
        median, worst = (r.get(f"law closure_out_of_sample_{k}", math.nan) for k in ("median", "max"))
        lines.append(f"| {CONTROLS[r['control']].symbol} = {r['value']:g} | " + " | ".join(cells)
                     + f" | {100 * median:.1f} %, {100 * worst:.0f} % |")
    return "\n".join(lines) + "\n"


def collapse_text(rows: list[dict], fits: list[dict], runs_by_setting: dict) -> str:
    """How well the 3D and the fitted 2D depth scalings put every setting's drops on one curve."""
    lines = ["", "beta: d ~ H^beta on each bed, H = h + d (3D: 1/3). Collapse of every drop from h > 0 "
             "(collapse.png), rms of log(d/D_b) about one power law:", ""]
    for label, exps in (("3D (Uehara et al.)", UEHARA), ("2D fitted", two_d_depth_exponents(rows, fits))):
        points = [collapse_points(runs, exps) for runs in distinct(runs_by_setting).values()]
        terms = " ".join(f"({CONTROLS[k].symbol})^{v:.2f}" for k, v in exps.items() if k != "beta")
        lines.append(f"- {label}: d/D_b against {terms} (H/D_b)^{exps['beta']:.2f}: "
                     f"rms {collapse_scatter(points):.3f}" if points else f"- {label}: no drops")
    return "\n".join(lines) + "\n"


def distinct(runs_by_setting: dict) -> dict:
    """The settings with drops of their own: the base configuration sits in every control, run once."""
    seen, out = set(), {}
    for key, runs in runs_by_setting.items():
        if runs and id(runs) not in seen:
            seen.add(id(runs))
            out[key] = runs
    return out


def figures(rows: list[dict], fits: list[dict], runs_by_setting: dict, out: Path) -> list[Path]:
    """scaling.png (each quantity against each control, log-log, with its fitted power law) and
    collapse.png (d/D_b against the 3D scaled drop distance of Uehara et al. and against the 2D fitted one)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    def readable(axis, locator):
        # Plain numbers at chosen ticks: matplotlib's default log labels overlap on ranges under a decade.
        axis.set_major_locator(locator)
        axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        axis.set_minor_formatter(ticker.NullFormatter())

    names = [n for n in CONTROLS if any(r["control"] == n for r in rows)]
    shown = ("d1/D_b", "(k/m)/(g/D_b)", "final_depth/D_b")
    fit_of = {(f["control"], f["quantity"]): f for f in fits}
    fig, axes = plt.subplots(len(shown), max(1, len(names)), figsize=(4 * max(1, len(names)), 9), squeeze=False)
    for j, name in enumerate(names):
        mine = [r for r in rows if r["control"] == name]
        for i, q in enumerate(shown):
            ax = axes[i, j]
            x = np.array([r["value"] for r in mine])
            y = np.array([r.get(q, math.nan) for r in mine], dtype=float)
            e = np.array([r.get(f"{q}_se", math.nan) for r in mine], dtype=float)
            ax.errorbar(x, y, np.nan_to_num(e), marker="o", capsize=3, ls="none")
            f = fit_of.get((CONTROLS[name].symbol, q))
            if f and math.isfinite(f["exponent"]):
                xs = np.geomspace(x.min(), x.max(), 20)
                ax.plot(xs, f["prefactor"] * xs ** f["exponent"], "-", lw=1,
                        label=f"exponent {f['exponent']:.2f} [{f['ci95_low']:.2f}, {f['ci95_high']:.2f}]")
                ax.legend(fontsize=7)
            ax.set_xscale("log"), ax.set_yscale("log")
            readable(ax.xaxis, ticker.FixedLocator(x)), readable(ax.yaxis, ticker.MaxNLocator(5))
            ax.set_xlabel(CONTROLS[name].symbol), ax.set_ylabel(q)
    fig.tight_layout()
    paths = [out / "scaling.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    settings = distinct(runs_by_setting)
    controls = list(dict.fromkeys(name for name, _ in settings))
    for ax, (title, exps) in zip(axes, (("3D (Uehara et al.)", UEHARA),
                                        ("2D fitted", two_d_depth_exponents(rows, fits)))):
        for (name, value), runs in settings.items():
            x, y = collapse_points(runs, exps)
            # A marker per control, a colour per setting within it: 12 settings outrun one colour cycle.
            shade = [v for n, v in settings if n == name].index(value)
            ax.plot(x, y, "osD^v"[controls.index(name) % 5], ms=3, color=f"C{shade}",
                    label=f"{CONTROLS[name].symbol} = {value:g}")
        terms = " ".join(f"({CONTROLS[k].symbol})^{v:.2f}" for k, v in exps.items() if k != "beta")
        ax.set_xscale("log"), ax.set_yscale("log")
        readable(ax.xaxis, ticker.LogLocator(subs=(1, 2, 5))), readable(ax.yaxis, ticker.LogLocator(subs=(1, 2, 5)))
        ax.set_xlabel(f"scaled drop distance {terms} (H/D_b)^{exps['beta']:.2f}", fontsize=8)
        ax.set_ylabel("d / D_b"), ax.set_title(title)
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    paths.append(out / "collapse.png")
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


def write_markdown(path: Path, text: str) -> None:
    with atomic_write(path) as fh:
        fh.write(text)

