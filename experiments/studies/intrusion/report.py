"""The driven-intrusion study's tables and figure: the force map, the fitted slope and drag, C'(z)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def map_rows(fmap, g: float) -> list[dict]:
    """intrusion.csv: one row a (speed, depth bin), SI and in units of V_c, D_b and the weight m g."""
    vc, w = math.sqrt(g * fmap.diameter), fmap.mass * g
    return [{"speed [m/s]": r["speed"], "speed/V_c": r["speed"] / vc, "depth [m]": r["depth"],
             "depth/D_b": r["depth"] / fmap.diameter, "force [N]": r["force"], "force_se [N]": r["force_se"],
             "force/(m g)": r["force"] / w, "force/(m g)_se": r["force_se"] / w, "n_beds": r["n_beds"]}
            for r in fmap.rows()]


def drag_rows(drag) -> list[dict]:
    """intrusion_drag.csv: C'(z) and the speed's exponent n(z) at each depth bin."""
    return [{"depth/D_b": z / drag.diameter, "C' [N s^2/m^2]": c, "C'_se": s, "exponent": n}
            for z, c, s, n in zip(drag.depth, drag.coefficient, drag.coefficient_se, drag.exponent)]


def markdown(fmap, numbers: dict, drag, entry: list[dict], g: float, command: str) -> str:
    vc, w, d = math.sqrt(g * fmap.diameter), fmap.mass * g, fmap.diameter
    lines = ["# Driven intrusion: F(z, v) at constant speed", "", f"Made by `{command}`.", "",
             "Force / (m g), mean over depth bins and bed realizations, +- its standard error over realizations.", "",
             "| z/D_b | " + " | ".join(f"v = {v / vc:.3g} V_c" for v in fmap.speeds) + " |",
             "|---|" + "---|" * len(fmap.speeds)]
    for j, z in enumerate(fmap.depth):
        lines.append(f"| {z / d:.3g} | " + " | ".join(f"{fmap.force[i, j] / w:.3g} +- {fmap.force_se[i, j] / w:.2g}"
                                                    for i in range(len(fmap.speeds))) + " |")
    lines += ["", "| fitted | value | se (the fit's) | se (jackknife over beds) |", "|---|---|---|---|"]
    for key in ("(k/m)/(g/D_b)", "d1/D_b"):
        lines.append(f"| {key} | {numbers[key]:.4g} | {numbers[key + '_se']:.2g} | {numbers[key + '_se over beds']:.2g} |")
    lines.append(f"| C (2D, m v^2/d1 = C rho_A D_b v^2) | {numbers['C']:.4g} | |")
    lines += ["", "| z/D_b | C' [N s^2/m^2] | exponent of v |", "|---|---|---|"]
    lines += [f"| {z / d:.3g} | {c:.3g} +- {s:.2g} | {n:.2f} |"
              for z, c, s, n in zip(drag.depth, drag.coefficient, drag.coefficient_se, drag.exponent)]
    lines += ["", "| v/V_c | entry peak / m g | half-peak depth / D_b (beds) | crossover depth / D_b | "
              "crossover time / T_c (beds; beyond the map) |", "|---|---|---|---|---|"]
    lines += [f"| {r['speed/V_c']:.3g} | {r['peak/(m g)']:.3g} +- {r['peak/(m g)_se']:.2g} | "
              f"{r['half-peak depth/D_b']:.3g} +- {r['half-peak depth/D_b_se']:.2g} ({r['n_relaxed']}) | "
              f"{r['crossover depth/D_b']:.3g} +- {r['crossover depth/D_b_se']:.2g} | "
              f"{r['crossover time/T_c']:.3g} +- {r['crossover time/T_c_se']:.2g} ({r['n_crossed']}; "
              f"{r['n_beyond_map']} > {r['crossover time/T_c beyond']:.2g}) |" for r in entry]
    return "\n".join(lines) + "\n"


def figure(fmap, drag, g: float, path: Path, free_fall: list[dict] = ()) -> Path:
    """(a) F(z)/(m g) at each speed; (b) C'(z) = (F - F_slowest)/(v^2 - v_slowest^2) against depth; with
    ``free_fall`` rows (free_fall_rows), (c) the map's law's final depths against the drops'."""
    vc, w, d = math.sqrt(g * fmap.diameter), fmap.mass * g, fmap.diameter
    fig, axes = plt.subplots(1, 3 if free_fall else 2, figsize=(15 if free_fall else 10, 4))
    a, b = axes[:2]
    for i, v in enumerate(fmap.speeds):
        a.errorbar(fmap.depth / d, fmap.force[i] / w, yerr=fmap.force_se[i] / w, marker="o", ms=3, capsize=2,
                   label=f"{v / vc:.3g} V$_c$")
    a.set_xlabel("z / D$_b$"), a.set_ylabel("F / m g"), a.set_yscale("log"), a.legend(fontsize=7)
    a.set_title("(a) the force at each drive speed", loc="left")
    b.errorbar(drag.depth / d, drag.coefficient, yerr=drag.coefficient_se, marker="o", capsize=2)
    b.axhline(drag.joint, color="k", ls=":", label=f"joint, past the surface: d1 = {drag.drag_length / d:.2f} D$_b$")
    b.set_xlabel("z / D$_b$"), b.set_ylabel("C' = (F - F$_{slowest}$) / (v$^2$ - v$_{slowest}^2$) [N s$^2$/m$^2$]")
    b.set_title("(b) the v$^2$ coefficient against depth", loc="left"), b.legend(fontsize=7)
    if free_fall:
        c = axes[2]
        x = [r["final_depth/D_b"] for r in free_fall]
        y = [r["predicted/D_b"] for r in free_fall]
        yerr = [[r["predicted/D_b"] - r["predicted/D_b_ci68_low"] for r in free_fall],
                [r["predicted/D_b_ci68_high"] - r["predicted/D_b"] for r in free_fall]]
        c.errorbar(x, y, xerr=[r["final_depth/D_b_se"] for r in free_fall], yerr=yerr, fmt="o", capsize=2)
        top = max(x + y) * 1.1
        c.plot([0, top], [0, top], "k:", label="the law predicts the drop")
        c.set_xlabel("free-fall final depth / D$_b$ (drops)"), c.set_ylabel("the map's law / D$_b$")
        c.set_title("(c) the driven law integrated for the drops", loc="left"), c.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
