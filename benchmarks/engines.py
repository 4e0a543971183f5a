"""Two engines on the same sweep, cell by cell: identical runs, outcome counts, times to consensus.

    python benchmarks/engines.py OLD_RESULTS NEW_RESULTS      # e.g. two `swarmsim sweep` folders

For every cell (the swept keys' values): how many replicates have the same trajectory
hash in both folders, correct / incorrect / none in each, Fisher's exact test on correct
vs not correct (:func:`swarmsim.summary.compare_reliability`), the median time to
consensus of the correct replicates and the Mann-Whitney U test on those times
(:func:`swarmsim.summary.compare_speed`). Both tests two-sided, no correction for the
number of cells. Also the sum of the runs' own wall times per folder.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from swarmsim.outcomes import count_outcomes
from swarmsim.results import read_results_csv
from swarmsim.summary import compare_reliability, compare_speed, factors


def _fmt_p(p: float) -> str:
    return "-" if math.isnan(p) else (f"{p:.2f}" if p >= 0.01 else f"{p:.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    args = parser.parse_args()
    old = [dict(r, engine="old") for r in read_results_csv(args.old / "results.csv")]
    new = [dict(r, engine="new") for r in read_results_csv(args.new / "results.csv")]
    keys = factors(old)
    cells = sorted({tuple(r[k] for k in keys) for r in old})
    hashes = {(tuple(r[k] for k in keys), r["replicate"]): r["trajectory_hash"] for r in old}
    print(f"| {' | '.join(keys)} | same runs | old c/i/n | new c/i/n | Fisher p | old median | new median | "
          "Mann-Whitney p |")
    print("|" + "---|" * len(keys) + "---:|---|---|---:|---:|---:|---:|")
    rows = old + new
    lowest = {"fisher": (math.inf, None), "mw": (math.inf, None)}
    for cell in cells:
        def in_cell(engine, cell=cell):
            return lambda row: row["engine"] == engine and tuple(row[k] for k in keys) == cell

        mine = [r for r in new if tuple(r[k] for k in keys) == cell]
        same = sum(hashes.get((cell, r["replicate"])) == r["trajectory_hash"] for r in mine)
        counts = {e: count_outcomes(r for r in rows if in_cell(e)(r)) for e in ("old", "new")}
        rel = compare_reliability(rows, in_cell("old"), in_cell("new"))
        spd = compare_speed(rows, in_cell("old"), in_cell("new"))
        for name, p in (("fisher", rel["p"]), ("mw", spd["p"])):
            if not math.isnan(p) and p < lowest[name][0]:
                lowest[name] = (p, cell)
        cin = {e: "/".join(str(counts[e][o]) for o in ("correct", "incorrect", "none")) for e in counts}
        print(f"| {' | '.join(cell)} | {same}/{len(mine)} | {cin['old']} | {cin['new']} | {_fmt_p(rel['p'])} | "
              f"{spd['median_a']:.0f} | {spd['median_b']:.0f} | {_fmt_p(spd['p'])} |")
    wall = {e: sum(float(r["wall_s"]) for r in rows if r["engine"] == e and r.get("wall_s")) for e in ("old", "new")}
    print(f"\nLowest Fisher p {_fmt_p(lowest['fisher'][0])} ({lowest['fisher'][1]}), lowest Mann-Whitney p "
          f"{_fmt_p(lowest['mw'][0])} ({lowest['mw'][1]}), over {len(cells)} cells.")
    print(f"Sum of the runs' wall times: old {wall['old']:.0f} s, new {wall['new']:.0f} s "
          f"({wall['old'] / max(wall['new'], 1e-9):.1f}x).")


if __name__ == "__main__":
    main()
