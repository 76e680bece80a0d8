"""How often the trend checks pass on independent sets of the check's size: is a verdict robust, or luck of the seeds?

    python experiments/studies/reliability/check_reliability.py RUNS_DIR [RUNS_DIR ...] [--group 6 [16 ...]] [--out DIR]

`bed2d check` judges one set of drops (by default 6 bed realizations x 8 impact
speeds). Here stored drops (any folders of runs: a sweep, an ensemble, a
drop_solver arm; pooled) are split into disjoint sets of --group consecutive
seeds, each as large as the check's, and the checks run on each set alone. A
trend that holds on a configuration should pass on nearly every set; one that
passes on some and fails on others is decided by which seeds were drawn. Only
stored drops are read (no simulation). Writes ``check_reliability.csv`` and
``.md`` in --out (default: the first RUNS_DIR).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from bed2d.analysis import AnalysisOptions, DropData, analyze
from bed2d.record import atomic_write
from bed2d.record import load_runs
from bed2d.analysis.trends import check_trends


def seed_groups(seeds, size: int) -> list[tuple[int, ...]]:
    """Disjoint sets of ``size`` consecutive seeds (sorted); a remainder smaller than ``size`` is left out."""
    s = sorted(set(seeds))
    return [tuple(s[i:i + size]) for i in range(0, len(s) - size + 1, size)]


def _seed(r) -> int:
    return r.seed if isinstance(r, DropData) else r.config.bed.seed


def check_groups(runs, size: int, options: AnalysisOptions | None = None) -> list[dict]:
    """The trend checks on each disjoint set of ``size`` seeds: one row per set, PASS/FAIL per trend.

    runs: :class:`bed2d.record.Run` objects (failed ones fail the set's "runs" check), or DropData.
    """
    rows = []
    for group in seed_groups([_seed(r) for r in runs], size):
        mine = [r for r in runs if _seed(r) in group]
        ok = [r for r in mine if getattr(r, "ok", True)]
        trends = check_trends(analyze(ok, options), n_runs=len(mine), failed=len(mine) - len(ok))
        rows.append({"group": size, "seeds": f"{group[0]}-{group[-1]}", "n_drops": len(mine),
                     **{t.label: t.passed for t in trends}, "measured": {t.label: t.measured for t in trends}})
    return rows


def to_markdown(rows: list[dict], folders) -> str:
    """Pass rates by set size, then each size's sets, then what failing trends measured."""
    labels = [k for k in rows[0] if k.startswith("(") or k == "runs"]
    sizes = sorted({r["group"] for r in rows})
    lines = ["# Trend checks on disjoint sets of bed realizations", "",
             "Drops from " + ", ".join(str(f) for f in folders) + ".", ""]
    if len(sizes) > 1:
        lines += ["Sets passed, by the number of realizations in a set:", "",
                  "| realizations a set | sets | drops a set | " + " | ".join(labels) + " |",
                  "|---|---|---|" + "---|" * len(labels)]
        for g in sizes:
            mine = [r for r in rows if r["group"] == g]
            lines.append(f"| {g} | {len(mine)} | {mine[0]['n_drops']} | "
                         + " | ".join(f"{sum(r[x] for r in mine)} of {len(mine)}" for x in labels) + " |")
        lines.append("")
    for g in sizes:
        mine = [r for r in rows if r["group"] == g]
        lines += [f"## Sets of {g} realizations", "",
                  "| seeds | drops | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
        lines += [f"| {r['seeds']} | {r['n_drops']} | " + " | ".join("pass" if r[x] else "**FAIL**" for x in labels)
                  + " |" for r in mine]
        lines.append("| passed | | " + " | ".join(f"{sum(r[x] for r in mine)} of {len(mine)}" for x in labels) + " |")
        lines += ["", "What each set measured, for the trends that failed somewhere:", ""]
        for x in labels:
            if not all(r[x] for r in mine):
                lines += [f"- {x}"] + [f"  - {r['seeds']}: {'pass' if r[x] else 'FAIL'}: {r['measured'][x]}"
                                       for r in mine]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", type=Path, nargs="+", metavar="RUNS_DIR")
    ap.add_argument("--group", type=int, nargs="+", default=[6],
                    help="seeds per set, one or more sizes (bed2d check's default: 6)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    for g in args.group:
        if g < 1:
            ap.error(f"--group: must be at least 1, got {g}")
    try:
        runs = [r for f in args.folders for r in load_runs(f)]
    except FileNotFoundError as exc:
        ap.error(str(exc))
    rows = []
    for g in sorted(set(args.group)):
        mine = check_groups(runs, g)
        if not mine:
            ap.error(f"--group {g}: the runs hold fewer seeds than one set")
        rows += mine
    out = args.out or args.folders[0]
    with atomic_write(out / "check_reliability.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=[k for k in rows[0] if k != "measured"])
        w.writeheader()
        w.writerows([{k: v for k, v in r.items() if k != "measured"} for r in rows])
    text = to_markdown(rows, args.folders)
    with atomic_write(out / "check_reliability.md") as fh:
        fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
