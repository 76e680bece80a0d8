"""The shape study's parts (experiments/studies/shapes/run.py): the shapes, their sweeps, the turn of the free ones.

Every shape is W = D_b wide at release and has the disk's mass per width (projectile.mass = 'disk'), so
they compare at equal m/W; every dimensionless number is in units of W and sqrt(W/g).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scaling.study import Control, box_line, read_rows, relative_cost, run_setting, setting_config

from bed2d import Config
from bed2d.analysis import mean_over_realizations
from bed2d.execution.sweep import SweepSpec

FIXED = {"disk": {}, **{f"nose-{a}": {"shape": "nose", "half_angle": float(a)} for a in (15, 30, 45, 60)},
         "square": {"shape": "plate", "aspect": 1.0}, "plate": {"shape": "plate", "aspect": 0.25}}
FREE = {f"nose-{a}-free{'-tilt-5' if tilt else ''}": {"shape": "nose", "half_angle": float(a), "angle": float(tilt),
                                                     "rotation": "free"}
        for a in (15, 30, 45, 60) for tilt in (0, 5)}
SETTINGS = {**{name: {**kw, "rotation": "fixed"} for name, kw in FIXED.items()}, **FREE}
QUICK = ("disk", "nose-30", "plate", "nose-30-free-tilt-5")
TURNED = math.radians(10)
"""A drop whose intruder turned by more than this from contact to rest counts as turned."""
_AS_GIVEN = Control("shape", "shape", (), (), lambda cfg, x: cfg, {})


def setting(base: Config, name: str, max_speed: float, box_rules: bool) -> Config:
    """The base with the setting's projectile, in the scaling study's box (16 W wide, 2 W below the
    deepest expected stop; deepened on a drop that comes nearer)."""
    return setting_config(base.replace(projectile=SETTINGS[name]), _AS_GIVEN, 0.0, max_speed, box_rules)


def as_deep_as_fixed(cfg: Config, name: str, rows: list[dict]) -> Config:
    """A free nose in a pile as deep as its fixed sibling's (``rows``: the finished settings) where that is
    deeper: one fill for both, and no pass spent finding that the rule's is too shallow."""
    fixed = name.split("-free")[0]
    row = next((r for r in rows if r["setting"] == fixed != name), None)
    if row is None or row["fill_depth/D_b"] * cfg.projectile.diameter <= cfg.bed.fill_depth:
        return cfg
    return cfg.replace(bed={"fill_depth": round(row["fill_depth/D_b"] * cfg.projectile.diameter, 9)})


def plan_line(name: str, cfg: Config, spec: SweepSpec) -> tuple[str, float]:
    n = len(spec.configs(cfg))
    cost = relative_cost(cfg, Config()) * n
    return f"{name}: {box_line(cfg)}, {n} drops, about {cost:.3g} default drops", cost


def run(name: str, cfg: Config, spec: SweepSpec, out: Path, options, box_rules: bool, **sweep) -> tuple[dict, list]:
    """One setting's sweep and its numbers (scaling.csv's columns), with how much its drops turned."""
    row, runs = run_setting(cfg, spec, out / name, options, box_rules, **sweep)
    p = cfg.projectile
    row = {"setting": name, "shape": p.shape, "half_angle": p.half_angle if p.shape == "nose" else math.nan,
           "aspect": p.aspect if p.shape == "plate" else math.nan, "angle": p.angle, "rotation": p.rotation, **row}
    if runs:
        at_top = at_top_speed(runs)
        for key, of in (("rotation/deg", lambda r: math.degrees(abs(r.summary.rotation))),
                        ("signed_rotation/deg", lambda r: math.degrees(r.summary.rotation)),  # + : the tilt's way
                        ("drift/W", lambda r: r.summary.drift / p.diameter)):
            row[key], row[f"{key}_se"], _ = mean_over_realizations([of(r) for r in at_top],
                                                                   [r.config.bed.seed for r in at_top])
        row["turned_fraction"] = float(np.mean([abs(r.summary.rotation) > TURNED for r in runs]))
        moving = [r for r in runs if r.summary.impact_speed > 0]   # the tilt, where there is one, is counter-clockwise
        row["counterclockwise_fraction"] = float(np.mean([r.summary.rotation > 0 for r in moving])) if moving \
            else math.nan
        onsets = [o for o in (turn_onset(r, p.diameter) for r in runs) if o is not None]
        row["turn_onset/W"], row["turn_onset/final_depth"] = (np.median(onsets, axis=0) if onsets
                                                               else (math.nan, math.nan))
    return row, runs


def at_top_speed(runs) -> list:
    """The drops of ``runs`` at their highest impact speed."""
    top = max(r.summary.impact_speed for r in runs)
    return [r for r in runs if math.isclose(r.summary.impact_speed, top, rel_tol=1e-6)]


def kept(earlier: Path, names) -> list[dict]:
    """``earlier``'s rows (a folder's shapes.csv) but those of the settings ``names`` about to run again:
    settings run at different times, one table. Read before the run, so --merge and --out may name one folder."""
    runs_again = set(names)
    return [r for r in read_rows(earlier / "shapes.csv") if r["setting"] not in runs_again]


def in_order(rows: list[dict]) -> list[dict]:
    """The rows in SETTINGS' order: the fixed shapes, then the free noses."""
    order = list(SETTINGS)
    return sorted(rows, key=lambda r: order.index(r["setting"]))


def depth_and_turn(run, width: float) -> tuple[np.ndarray, np.ndarray]:
    """A drop's depth [W] and turn since contact [deg], from contact to rest."""
    t = run.trajectory
    after = t.t >= 0
    return -t.z[after] / width, np.degrees(t.angle[after] - t.angle[np.argmax(after)])


def turn_onset(run, width: float) -> tuple[float, float] | None:
    """Where a drop first turned past TURNED: its depth [W] and that depth over its final depth;
    None if it never did."""
    depth, turn = depth_and_turn(run, width)
    past = np.abs(turn) > math.degrees(TURNED)
    if not past.any():
        return None
    at = depth[np.argmax(past)]
    return float(at), float(at * width / run.summary.final_depth)


PANELS = (("final_depth/D_b", "d/W at the top speed"), ("stop_time/T_c", "t_stop/T_c, the fast half"),
          ("d1/D_b", "d1/W (fixed depths)"), ("(k/m)/(g/D_b)", "(k/m)/(g/W)"), ("law F0/(m g)", "law F0/(m g)"),
          ("law D_b/d1", "law W/d1"), ("rotation/deg", "turn at the top speed [deg]"))


def figure(rows: list[dict], runs_by_setting: dict, out: Path) -> Path:
    """shapes.png: each number of PANELS against the setting (error bars: standard errors over beds), and the
    free noses' turn against depth at the top speed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5))
    names = [r["setting"] for r in rows]
    for ax, (q, label) in zip(axes.flat, PANELS):
        y = [r.get(q, math.nan) for r in rows]
        e = [r.get(f"{q}_se", math.nan) for r in rows]
        ax.errorbar(range(len(rows)), y, np.nan_to_num(e), marker="o", ls="none", capsize=3)
        ax.set_xticks(range(len(rows)), names, rotation=60, ha="right", fontsize=7)
        ax.set_ylabel(label)
    ax = axes.flat[-1]
    for k, (name, runs) in enumerate((n, r) for n, r in runs_by_setting.items() if SETTINGS[n]["rotation"] == "free"):
        for j, r in enumerate(at_top_speed(runs)):
            ax.plot(*depth_and_turn(r, r.config.projectile.diameter), color=f"C{k}", lw=0.8,
                    label=name if j == 0 else None)
    ax.set_xlabel("depth [W]"), ax.set_ylabel("turn since contact at the top speed [deg]")
    if ax.lines:   # no free nose among the settings run: nothing to label
        ax.legend(fontsize=6)
    fig.tight_layout()
    path = out / "shapes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
