"""Figures in the style of Katsuragi & Durian (2007), Figs. 1-3, each with the data behind it as CSV.

Drawing only: everything plotted comes from a :class:`bed2d.analysis.ForceLawResult`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis import forcelaw  # noqa: E402
from ..analysis import ForceLawResult, collapse_samples  # noqa: E402

CMAP = "viridis"


def _write_csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def _speed_colors(res: ForceLawResult):
    v0 = np.array([d.impact_speed for d in res.drops])
    norm = matplotlib.colors.Normalize(0, max(v0.max(), 1e-9))
    cmap = plt.get_cmap(CMAP)
    return [cmap(norm(v)) for v in v0], matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)


def figure1(res: ForceLawResult, out: Path) -> Path:
    """z, v and a + g against t, coloured by impact speed; insets t_stop(v0) and a + g(z) at the slowest impact."""
    colors, mappable = _speed_colors(res)
    fig, axes = plt.subplots(3, 1, figsize=(7, 10), sharex=True)
    rows = []
    for d, col in zip(res.drops, colors):
        keep = d.t >= 0
        axes[0].plot(d.t[keep] * 1e3, d.z[keep] * 1e2, color=col, lw=1)
        axes[1].plot(d.t[keep] * 1e3, d.v[keep], color=col, lw=1)
        axes[2].plot(d.t[keep] * 1e3, d.a_smooth[keep] + d.gravity, color=col, lw=0.8)
        rows += [(d.label, d.impact_speed, t, z, v, a + d.gravity) for t, z, v, a in
                 zip(d.t[keep], d.z[keep], d.v[keep], d.a_smooth[keep])]
    axes[0].set_ylabel("z [cm]")
    axes[1].set_ylabel("v [m/s]")
    axes[2].set_ylabel("a + g [m/s$^2$] (smoothed)")
    axes[2].set_xlabel("t [ms]")
    for ax, tag in zip(axes, "abc"):
        ax.text(0.01, 0.92, f"({tag})", transform=ax.transAxes)
    fig.colorbar(mappable, ax=axes, label="impact speed |v$_0$| [m/s]", shrink=0.6)

    tc, vc = res.T_c, res.V_c
    ins = axes[1].inset_axes([0.55, 0.12, 0.4, 0.45])
    v0 = np.array([d.impact_speed for d in res.drops])
    ts = np.array([d.stop_time for d in res.drops])
    ins.scatter(v0, ts * 1e3, c=colors, s=12)
    ins.axhline(tc * 1e3, ls="--", color="gray", lw=0.8)
    ins.axvline(vc, ls=":", color="gray", lw=0.8)
    ins.set_xlabel("|v$_0$| [m/s]", fontsize=7)
    ins.set_ylabel("t$_{stop}$ [ms]", fontsize=7)
    ins.tick_params(labelsize=6)
    ins.set_title(f"dashed: T$_c$={tc * 1e3:.0f} ms, dotted: V$_c$={vc:.2f} m/s", fontsize=6)

    slow = res.drops[int(np.argmin(v0))]
    ins2 = axes[2].inset_axes([0.55, 0.45, 0.4, 0.45])
    m = slow.moving
    ins2.plot(-slow.z[m] * 1e2, slow.a_smooth[m] + slow.gravity, color=colors[int(np.argmin(v0))], lw=1)
    s = np.linspace(0, max(1e-9, -slow.z[m].min()), 50)
    ins2.plot(s * 1e2, res.k_over_m * s, "k--", lw=0.8, label="k|z|/m")
    ins2.set_xlabel("|z| [cm]", fontsize=7)
    ins2.set_ylabel("a + g [m/s$^2$]", fontsize=7)
    ins2.tick_params(labelsize=6)
    ins2.legend(fontsize=6)
    ins2.set_title(f"slowest impact, |v$_0$| = {slow.impact_speed:.2f} m/s", fontsize=6)

    path = out / "figure1.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    _write_csv(out / "figure1.csv", ["drop", "impact_speed_m_s", "t_s", "z_m", "v_m_s", "a_plus_g_smooth_m_s2"], rows)
    return path


def figure2(res: ForceLawResult, out: Path) -> Path:
    """Final depth against H = h + d and against |v0|; the jump in a at stoppage; predicted against measured depth."""
    laws = res.laws
    d, v0, jump = res.per_drop("final_depth"), res.per_drop("impact_speed"), res.per_drop("accel_jump")
    H = res.per_drop("height") + d
    pred = laws.predicted_final_depth
    colors, _ = _speed_colors(res)
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))

    a = ax[0, 0]
    a.scatter(H * 1e2, d * 1e2, c=colors, s=18)
    d0 = laws.depth_vs_total_drop.d0
    hh = np.geomspace(max(H.min(), 1e-4), H.max(), 50)
    a.plot(hh * 1e2, (d0**2 * hh) ** (1 / 3) * 1e2, "k-", lw=1,
           label=f"(d$_0^2$H)$^{{1/3}}$, d$_0$={d0 * 1e2:.2f} cm, R$^2$={laws.depth_vs_total_drop.r2:.3f}")
    a.set_xscale("log"), a.set_yscale("log")
    a.set_xlabel("total drop distance H = h + d [cm]"), a.set_ylabel("final depth d [cm]")
    a.legend(fontsize=7), a.set_title("(a)", loc="left")

    a = ax[0, 1]
    a.scatter(v0, d * 1e2, c=colors, s=18)
    lf = laws.depth_vs_speed
    vv = np.linspace(0, v0.max(), 20)
    a.plot(vv, (lf.intercept + lf.slope * vv) * 1e2, "k-", lw=1,
           label=f"d$_0$ + $\\alpha$|v$_0$|: d$_0$={lf.intercept * 1e2:.2f} cm, "
                 f"$\\alpha$={lf.slope * 1e3:.1f} ms, R$^2$={lf.r2:.3f}")
    a.set_xlabel("impact speed |v$_0$| [m/s]"), a.set_ylabel("final depth d [cm]")
    a.legend(fontsize=7), a.set_title("(b)", loc="left")

    a = ax[1, 0]
    a.scatter(d * 1e2, jump, c=colors, s=18, label="measured")
    dd = np.linspace(0, d.max(), 20)
    a.plot(dd * 1e2, -res.gravity + res.k_over_m * dd, "k--", lw=1, label=f"-g + (k/m) d, k/m = {res.k_over_m:.0f} s$^{{-2}}$")
    jf = laws.accel_jump_vs_depth
    a.plot(dd * 1e2, jf.intercept + jf.slope * dd, "r-", lw=0.8,
           label=f"line fit: slope {jf.slope:.0f} s$^{{-2}}$, intercept {jf.intercept:.1f} m/s$^2$")
    a.set_xlabel("final depth d [cm]"), a.set_ylabel("jump in a at stoppage $\\Delta$a [m/s$^2$]")
    a.legend(fontsize=7), a.set_title("(c)", loc="left")

    a = ax[1, 1]
    a.scatter(d * 1e2, pred * 1e2, c=colors, s=18)
    lim = [0, max(np.nanmax(d), np.nanmax(pred) if np.isfinite(pred).any() else 0) * 1.1e2]
    a.plot(lim, lim, "k:", lw=0.8)
    a.set_xlabel("measured final depth [cm]"), a.set_ylabel("final depth predicted by the fitted law [cm]")
    a.set_title(f"(d) rms relative error {laws.predicted_depth_rel_error_rms:.1%}", loc="left")
    fig.tight_layout()
    path = out / "figure2.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    _write_csv(out / "figure2.csv",
               ["seed", "height_m", "impact_speed_m_s", "final_depth_m", "total_drop_m", "stop_time_s",
                "accel_jump_m_s2", "predicted_final_depth_m"],
               zip(res.per_drop("seed"), res.per_drop("height"), v0, d, H, res.per_drop("stop_time"), jump, pred))
    return path


def figure3(res: ForceLawResult, out: Path) -> Path:
    """(a) a + g against v at the fixed depths with the common-d1 fits, inset against v^2; (b) the friction
    collapse; with closed laws, (c) F(s)/m and (d) c(s) against depth, tabulated with their 68 % bands."""
    if res.closure:
        fig, axes = plt.subplots(2, 2, figsize=(12, 10))
        (a, b), (c_ax, d_ax) = axes
    else:
        fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5))
    pts, joint = res.points, res.joint
    cmap = plt.get_cmap("plasma")
    ins = a.inset_axes([0.08, 0.55, 0.38, 0.4])
    for i, z in enumerate(res.depths):
        sel = pts.depth == i
        if not sel.any():
            continue
        col = cmap(i / max(1, len(res.depths) - 1))
        a.scatter(-pts.v[sel], pts.a_plus_g[sel], color=col, s=14, label=f"z = {z * 1e2:.2f} cm")
        vv = np.linspace(0, -pts.v[sel].min(), 40)
        a.plot(vv, joint["F_over_m"][i] + joint["c"] * vv**2, color=col, lw=1)
        ins.scatter(pts.v2[sel], pts.a_plus_g[sel], color=col, s=6)
        ins.plot(vv**2, joint["F_over_m"][i] + joint["c"] * vv**2, color=col, lw=0.8)
    a.set_xlabel("speed |v| [m/s]"), a.set_ylabel(f"a + g [m/s$^2$] ({res.options.acceleration})")
    d1 = res.drag_length
    a.set_title(f"(a) common fit: d$_1$ = {d1 * 1e2:.2f} cm = {d1 / res.diameter:.2f} D$_b$", loc="left")
    a.legend(fontsize=7, loc="lower right")
    ins.set_xlabel("v$^2$ [m$^2$/s$^2$]", fontsize=7), ins.tick_params(labelsize=6)

    s, f, r = collapse_samples(res.drops, joint["c"])
    colors, mappable = _speed_colors(res)
    for i, col in enumerate(colors):
        sel = r == i
        b.plot(-s[sel] * 1e2, f[sel], color=col, lw=0.6, alpha=0.8)
    binned = res.collapse["binned"]
    b.errorbar(-np.array(binned["depth"]) * 1e2, binned["F_over_m"], yerr=binned["spread_between_drops"],
               fmt="s", color="k", ms=3, lw=0.8, label="binned mean ± spread between drops")
    b.scatter(res.depths * 1e2, joint["F_over_m"], facecolors="none", edgecolors="r", s=40, zorder=5,
              label="F$_i$/m from (a)")
    zz = np.linspace(0, s.max(), 100)
    b.plot(-zz * 1e2, res.k_over_m * zz, "k--", label=f"k|z|/m, k/m = {res.k_over_m:.0f} s$^{{-2}}$")
    d0 = res.collapse["d0"]
    if math.isfinite(d0) and math.isfinite(d1):
        b.plot(-zz * 1e2, forcelaw.friction_form(zz, d0, d1, res.gravity), "k:",
               label=f"g{{1+[3(z/d$_0$)$^2$-1]e$^{{-2|z|/d_1}}$}}, d$_0$ = {d0 * 1e2:.2f} cm")
    b.set_xlabel("z [cm]"), b.set_ylabel("F(z)/m = a + g - v$^2$/d$_1$ [m/s$^2$]")
    b.set_title("(b) friction collapse", loc="left")
    b.legend(fontsize=7)
    fig.colorbar(mappable, ax=b, label="|v$_0$| [m/s]")
    if res.closure:
        _depth_profiles(res, c_ax, d_ax, out)
    fig.tight_layout()
    path = out / "figure3.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    _write_csv(out / "figure3a.csv", ["drop", "depth_m", "v_m_s", "v2_m2_s2", "a_plus_g_m_s2"],
               zip([res.drops[i].label for i in pts.run], res.depths[pts.depth], pts.v, pts.v2, pts.a_plus_g))
    _write_csv(out / "figure3b.csv", ["drop", "z_m", "F_over_m_m_s2"],
               zip([res.drops[i].label for i in r], -s, f))
    return path


def _depth_profiles(res: ForceLawResult, c_ax, d_ax, out: Path) -> None:
    """Figure 3 (c), (d): the closed laws' F(s)/m and c(s) against s/D_b; the fixed depths' own c."""
    D, g = res.diameter, res.gravity
    tab = res.closure.closures["tabulated"]
    s = tab.law.grid
    band = tab.profile_ci68
    x = np.linspace(0, s[-1], 200)
    c_ax.plot(s / D, tab.law.F_coef / g, "ko-", ms=3, label=f"tabulated (r = {tab.law.entry_speed_ratio:.2f})")
    d_ax.plot(s / D, tab.law.c_coef * D, "ko-", ms=3, label="tabulated")
    if band:
        c_ax.fill_between(s / D, np.array(band["F_over_m"][0]) / g, np.array(band["F_over_m"][1]) / g,
                          color="k", alpha=0.15, label="68 % over realizations")
        d_ax.fill_between(s / D, np.array(band["c"][0]) * D, np.array(band["c"][1]) * D, color="k", alpha=0.15)
    rows = [("tabulated", si, F, c) for si, F, c in zip(s, tab.law.F_coef, tab.law.c_coef)]
    for name, style in (("paper_entry", "b--"), ("paper", "r:")):
        law = res.closure.closures[name].law
        c_ax.plot(x / D, law.F_over_m(x) / g, style, label=law.form.description)
        d_ax.plot(x / D, law.c(x) * D, style, label=law.form.description)
        rows += [(name, si, F, c) for si, F, c in zip(s, law.F_over_m(s), law.c(s))]
    fixed = [p for p in res.fixed_depths if p.fitted]
    d_ax.errorbar([abs(p.depth) / D for p in fixed], [p.c * D for p in fixed],
                  yerr=[p.error * D if math.isfinite(p.error) else 0 for p in fixed], fmt="s", color="g", ms=4,
                  label="each fixed depth alone, (a)")
    c_ax.set_xlabel("depth s / D$_b$"), c_ax.set_ylabel("F(s) / (m g)")
    c_ax.set_title("(c) friction of the closed laws", loc="left"), c_ax.legend(fontsize=7)
    d_ax.set_xlabel("depth s / D$_b$"), d_ax.set_ylabel("c(s) D$_b$ = D$_b$/d$_1$")
    d_ax.set_title("(d) v$^2$ drag of the closed laws", loc="left"), d_ax.legend(fontsize=7)
    _write_csv(out / "figure3c.csv", ["law", "depth_m", "F_over_m_m_s2", "c_1_m"], rows)


def figure4(res: ForceLawResult, out: Path) -> Path:
    """The closed laws against the drops: (a) predicted against measured final depth for each law;
    (b) z(t) of the best law and of the paper's against three drops."""
    D = res.diameter
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5))
    rows = []
    markers = {"tabulated": "o", "paper_entry": "s", "paper": "x"}
    for name, c in res.closure.closures.items():
        pred = (1 + c.depth_error) * c.final_depth
        sm = c.summary()["final_depth_in_sample"]
        a.scatter(c.final_depth / D, pred / D, marker=markers.get(name, "o"), s=16,
                  label=f"{c.law.form.description}: median {sm['median']:.1%}, worst {sm['max']:.1%}")
        rows += [(name, d.label, d.impact_speed, m, p) for d, m, p in zip(res.drops, c.final_depth, pred)]
    top = max(c.final_depth.max() for c in res.closure.closures.values()) / D * 1.15
    a.plot([0, top], [0, top], "k:", lw=0.8)
    a.set_xlabel("measured final depth / D$_b$"), a.set_ylabel("final depth of the law / D$_b$")
    a.set_title("(a) each law integrated from each drop's impact speed", loc="left"), a.legend(fontsize=7)

    v0 = res.per_drop("impact_speed")
    speeds = np.unique(v0[v0 > 0])
    picks = [int(np.nonzero(v0 == speeds[j])[0][0]) for j in sorted({0, len(speeds) // 2, len(speeds) - 1})
             ] if len(speeds) else []
    best, paper = res.closure.best.law, res.closure.closures["paper"].law
    zrows = []
    for i, col in zip(picks, ("tab:blue", "tab:green", "tab:red")):
        d = res.drops[i]
        t = d.t[d.t >= 0]
        b.plot(t * 1e3, d.z[d.t >= 0] / D, color=col, lw=1.5, label=f"drop, |v$_0$| = {d.impact_speed:.2f} m/s")
        # z only up to the drop's last sample: integrating on to the law's t_max changes none of it
        zb, zp = (law.integrate([d.impact_speed], t_out=t, t_max=t[-1])["z"][0] for law in (best, paper))
        b.plot(t * 1e3, zb / D, "--", color=col, lw=1)
        b.plot(t * 1e3, zp / D, ":", color=col, lw=1)
        zrows += [(d.label, ti, zi, zbi, zpi) for ti, zi, zbi, zpi in zip(t, d.z[d.t >= 0], zb, zp)]
    b.set_xlabel("t [ms]"), b.set_ylabel("z / D$_b$")
    b.set_title(f"(b) dashed: {best.form.name}; dotted: paper", loc="left"), b.legend(fontsize=7)
    fig.tight_layout()
    path = out / "figure4.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    _write_csv(out / "figure4a.csv", ["law", "drop", "impact_speed_m_s", "final_depth_m", "law_final_depth_m"], rows)
    _write_csv(out / "figure4b.csv", ["drop", "t_s", "z_m", "z_best_law_m", "z_paper_law_m"], zrows)
    return path


def all_figures(res: ForceLawResult, out: str | Path) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures = [figure1(res, out), figure2(res, out), figure3(res, out)]
    return figures + ([figure4(res, out)] if res.closure else [])
