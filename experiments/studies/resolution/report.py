"""The resolution study's table and figure: each setting, each quantity's limit, the solver arms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scaling.report import _pm, write_markdown
from scaling.study import write_csv

from .study import ARMS_CSV, FAMILIES, GRAINS, P_RANGE, fit_saturating, in_order, limits

SHOWN = ("d1/D_b", "(k/m)/(g/D_b)", "final_depth/D_b", "stop_time/T_c", "law F0/(m g)", "law D_b/d1")


def _interval(row: dict, key: str) -> str:
    lo, hi = row[f"{key}_ci95_low"], row[f"{key}_ci95_high"]
    return f" [{lo:.3g}, {hi:.3g}]" if math.isfinite(lo) and math.isfinite(hi) else ""


def _num(x: float, form: str = ".3g") -> str:
    return format(x, form) if math.isfinite(x) else "n/a"


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %" if math.isfinite(x) else "n/a"


def write_report(rows: list[dict], arms: list[dict], out: Path, command: str, default_ratio: float) -> str:
    """Every setting's row and the arms' (resolution.csv, resolution_arms.csv), each quantity's limit (limits.csv), the
    table (resolution.md) and the figure (resolution.png) in ``out``; returns the table."""
    rows = in_order(rows)
    fits = limits(rows, default_ratio)
    write_csv(out / "resolution.csv", rows)
    if arms:
        write_csv(out / ARMS_CSV, arms)
    write_csv(out / "limits.csv", fits)
    text = markdown(rows, fits, arms, command, default_ratio)
    write_markdown(out / "resolution.md", text)
    figure(rows, out, default_ratio)
    return text


def markdown(rows: list[dict], fits: list[dict], arms: list[dict], command: str, default_ratio: float) -> str:
    lines = ["# Resolution: the impact against D_b/d", "", f"Made by `{command}`.", "",
             "grains: D_b fixed, finer grains; size: grains fixed, a larger projectile. Errors are standard "
             "errors over bed realizations (the closed law's: jackknife, one bed left out at a time).", "",
             "| setting | D_b/d | drops | beds | grains | box W x H [D_b] | iterations | dt [s] | d1/D_b | "
             "(k/m)/(g/D_b) | d/D_b at top speed | t_stop/T_c | law F0/(m g) | law D_b/d1 | cost [core-min] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['family']} | {r['value']:g} | {r['n_drops']} | {r['n_beds']} | {r.get('n_grains')} | "
                     f"{r['width/D_b']:.0f} x {r['fill_depth/D_b']:.1f} | {r['iterations']} | {r.get('dt', math.nan):.4g} | "
                     + " | ".join(_pm(r, q) for q in ("d1/D_b", "(k/m)/(g/D_b)", "final_depth/D_b", "stop_time/T_c",
                                                      "law F0/(m g)", "law D_b/d1"))
                     + f" | {r['wall_time'] / 60:.0f} |")
    lines += ["", f"Limits, on the grains family: y = y_inf + A (d/D_b)^p (95 % interval of y_inf: Student's t on "
              f"settings - 3), and with p = 1 (a correction linear in d/D_b; settings - 2), the default's (D_b/d = "
              f"{default_ratio:g}) distance from each y_inf, and power laws y ~ (D_b/d)^b in both families.", "",
              "| quantity | y_inf [95 %] | p | default | default / y_inf - 1 | y_inf, p = 1 [95 %] | reduced chi^2 | "
              "default / y_inf - 1 | b, grains [95 %] | b, size [95 %] |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for f in fits:
        lines.append(f"| {f['quantity']} | {_num(f['y_inf'])}{_interval(f, 'y_inf')} | {_num(f['p'], '.2g')} | "
                     f"{_num(f['default'])} | {_pct(f['default_from_limit'])} | "
                     f"{_num(f['y_inf p=1'])}{_interval(f, 'y_inf p=1')} | {_num(f['reduced_chi2 p=1'], '.2g')} | "
                     f"{_pct(f['default_from_limit p=1'])} | "
                     + " | ".join(f"{_num(f[f'{m.name} exponent'], '.2f')}{_interval(f, f'{m.name} exponent')}"
                                  for m in FAMILIES) + " |")
    if arms:
        lines += ["", "The solver against physics: the final depth of each arm's drop over the same drop on the "
                  "same bed at the rule's settings, -1, mean ± standard error over beds.", "",
                  "| setting | arm | impact speed [V_c] | change of the final depth | beds |", "|---|---|---|---|---|"]
        lines += [f"| {a['setting']} | {a['arm']} | {a['speed/V_c']:g} | {100 * a['change']:+.2f} ± "
                  f"{100 * a['change_se']:.2f} % | {a['n_beds']} |" for a in arms]
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], out: Path, default_ratio: float) -> Path:
    """resolution.png: each quantity against d/D_b, both families, the saturating fit and its limit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 7))
    for ax, q in zip(axes.flat, SHOWN):
        shown = []   # the data and the limit set each panel's scale; a wider interval is cut
        for k, family in enumerate(FAMILIES):
            mine = sorted((r for r in rows if r["family"] == family.name), key=lambda r: r["value"])
            x = np.array([1 / r["value"] for r in mine])
            y = np.array([r.get(q, math.nan) for r in mine], dtype=float)
            e = np.array([r.get(f"{q}_se", math.nan) for r in mine], dtype=float)
            ax.errorbar(x, y, np.nan_to_num(e), marker="os"[k], capsize=3, ls="none", color=f"C{k}",
                        label=f"{family.name} ({'D_b' if family is GRAINS else 'd'} fixed)")
            shown += [*(y - np.nan_to_num(e)), *(y + np.nan_to_num(e))]
            sat = fit_saturating(x, y, e) if family is GRAINS else None
            if sat and 1.01 * P_RANGE[0] < sat["p"] < 0.99 * P_RANGE[1]:   # p at an edge: no limit to draw
                xs = np.linspace(0, x.max(), 50)
                ax.plot(xs, sat["y_inf"] + sat["A"] * xs ** sat["p"], "-", lw=1, color="C0")
                ax.errorbar([0], [sat["y_inf"]], [[sat["y_inf"] - sat["ci95"][0]], [sat["ci95"][1] - sat["y_inf"]]],
                            marker="*", color="C3", capsize=3, label="limit [95 %]")
                ax.set_title(f"limit {sat['y_inf']:.3g} [{sat['ci95'][0]:.3g}, {sat['ci95'][1]:.3g}]", fontsize=8)
                shown.append(sat["y_inf"])
        shown = np.array(shown, dtype=float)
        shown = shown[np.isfinite(shown)]
        if shown.size and shown.max() > shown.min():
            lo, hi = shown.min(), shown.max()
            ax.set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
        ax.axvline(1 / default_ratio, color="0.7", lw=0.8)
        ax.set_xlabel("d / D_b"), ax.set_ylabel(q)
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "resolution.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
