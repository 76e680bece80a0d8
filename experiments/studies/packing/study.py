"""The packing study's parts (experiments/studies/packing/run.py): the protocols' reach, and the sweeps at target packings."""

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from scaling.study import Control, box_line, relative_cost, run_setting, setting_config, write_csv

from bed2d import Config, get_bed
from bed2d.analysis import AnalysisError, AnalysisOptions, drop_data, mean_over_realizations
from bed2d.analysis.closure import closure
from bed2d.analysis.laws import FORMS
from bed2d.execution.sweep import SweepSpec
from bed2d.sim.bed import packing_under

RANGE = {**{f"pour_friction-{mu:g}": {"pour_friction": mu} for mu in (0.0, 0.1, 0.2, 0.5, 1.0, 2.0)},
         "tap-10x2g": {"preparation": "tap", "taps": 10, "tap_amplitude": 2.0},
         "pour_friction-2-drag-90": {"pour_friction": 2.0, "pour_drag": 90.0}, "drag-90": {"pour_drag": 90.0}}
"""Every protocol --range measures. Those poured above the drop's friction (1, 2) are settled again at it."""
PACKING = Control("packing", "phi", (0.79, 0.81, 0.83, 0.84), (0.77, 0.80),
                  lambda cfg, x: cfg.replace(bed={"packing_fraction": x}), {})
PREPARATIONS = ("drag-90", "default", "pour_friction-0.2", "pour_friction-0")
"""The study's settings by protocol, loosest to densest (a slow deposition at the drop's friction, the
default's own pour, pours at 0.2 and 0: docs/packing.md), each bed one pour, no search."""
PROTOCOLS = {"default": {}, **RANGE}
"""Every preparation by name: the bed fields it sets ("default": none)."""
PROTOCOL = Control("preparation", "protocol", PREPARATIONS, ("drag-90", "pour_friction-0"),
                   lambda cfg, name: cfg.replace(bed=PROTOCOLS[name]) if PROTOCOLS[name] else cfg, {})


def measure(name: str, cfg: Config) -> dict:
    """One bed of the range: its packing under the impact point and in the bulk."""
    bed, _ = get_bed(cfg.bed, cfg.solver)
    p = packing_under(bed, cfg.bed.width / 2 + cfg.projectile.x_offset, cfg.projectile.diameter)
    return {"protocol": name, "seed": cfg.bed.seed, "packing_fraction": p["packing_fraction"],
            "bulk_area_fraction": bed.stats["area_fraction"],
            **{k: bed.stats[k] for k in ("coordination", "rattler_fraction", "settle_time", "settled")}}


def reach(base: Config, seeds, workers: int, out: Path, protocols=None) -> int:
    protocols = {name: PROTOCOLS[name] for name in protocols} if protocols else RANGE
    jobs = [(name, base.replace(bed={**change, "seed": s})) for name, change in protocols.items() for s in seeds]
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(measure, *zip(*jobs)))
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "range.csv", rows)
    for name in protocols:
        mine = [r for r in rows if r["protocol"] == name]
        phi, se, n = mean_over_realizations([r["packing_fraction"] for r in mine], [r["seed"] for r in mine])
        print(f"{name:18s} under the impact point {phi:.4f} +- {se:.4f} ({n} beds), bulk "
              f"{sum(r['bulk_area_fraction'] for r in mine) / len(mine):.4f}")
    print(f"wrote {out / 'range.csv'}")
    return 0


def study(base: Config, settings, spec: SweepSpec, args, control: Control = PACKING) -> tuple[list[dict], dict]:
    """A sweep at each setting of ``control``: a target packing (PACKING) or a protocol's name (PROTOCOL);
    each setting's row and its drops at rest by setting name."""
    options = AnalysisOptions(n_bootstrap=50, depths_in_diameters=(0.25, 0.5, 0.75)) if args.quick else None
    rows, runs_by_setting = [], {}
    for value in settings:
        cfg = setting_config(base, control, value, spec.max_speed, box_rules=not args.quick)
        name = f"packing-{value:g}" if control is PACKING else value
        print(f"{name}: {box_line(cfg)}, {len(spec.configs(cfg))} drops, about {relative_cost(cfg, base) * len(spec.configs(cfg)):.0f} default drops"
              + (" and the searches" if control is PACKING else ""))
        if args.plan:
            continue
        row, runs = run_setting(cfg, spec, args.out / name, options, box_rules=not args.quick,
                                workers=args.workers)
        runs_by_setting[name] = runs
        reached = {"preparation": name, **({"target": value} if control is PACKING else {})}
        for key in ("packing_fraction", "coordination"):  # each bed's, its mean over beds
            mean, se, _ = mean_over_realizations([r.bed_stats[key] for r in runs], [r.config.bed.seed for r in runs])
            reached.update({key: mean, f"{key}_se": se})
        rows.append({**reached, **row, **held_drag_closure(runs, row)})
    return rows, runs_by_setting


def held_drag_closure(runs, row: dict) -> dict:
    """The closed law (paper_entry) refitted with d1 held at the fixed depths' (``row``'s d1/D_b): its
    closure out of sample, median and worst. Where the free fit's d1 departs from the fixed depths', this
    says whether one d1 still closes the final depths."""
    if row.get("analysis") != "ok" or not row["d1/D_b"] > 0:
        return {}
    form = next(f for f in FORMS if f.name == "paper_entry")
    d1 = row["d1/D_b"] * runs[0].config.projectile.diameter
    try:
        out = closure([drop_data(r) for r in runs], form, n_resamples=0, drag=1 / d1).summary()
    except AnalysisError:
        return {}
    return {f"held-d1 closure_out_of_sample_{k}": out["final_depth_out_of_sample"][k] for k in ("median", "max")}
