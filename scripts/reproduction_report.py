"""Print the tables and tests of docs/reproduction.md from sweep results.

    python scripts/reproduction_report.py results      # results/{fig2,fig4a,fig4b,ablation}

Each folder is what ``swarmsim sweep scenarios/paper/NAME.yaml --out results/NAME``
writes; missing folders are skipped. Speed claims are tested with a two-sided
Mann-Whitney U test on the correct replicates' times to consensus, reliability
claims with a two-sided Fisher exact test on the counts of correct replicates.
The ablation compares every variant with the baseline, cell by cell.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from swarmsim.batch import read_results_csv
from swarmsim.summary import compare_reliability, compare_speed, summarise, summary_markdown

FIGURES = ("fig2", "fig4a", "fig4b")
LAYOUTS = ("continuous", "distributed", "uniform")


def speed_tests(rows: list[dict]) -> str:
    lines = ["| layout | strategy | comparison | median A | median B | n A | n B | U | p (speed) "
             "| correct A | correct B | p (reliability) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    layouts = sorted({r["comms.layout"] for r in rows} & set(LAYOUTS), key=LAYOUTS.index) if rows and "comms.layout" in rows[0] else [None]
    for layout in layouts:
        for strategy in ("dc", "dmmd", "mfdm"):
            for a, b in (("rb", "cag"), ("rb", "caco"), ("cag", "caco")):
                def pick(m, layout=layout, strategy=strategy):
                    return lambda r: (layout is None or r["comms.layout"] == layout) and \
                        r["decision.strategy"] == strategy and r["planner.movement"] == m
                res = compare_speed(rows, pick(a), pick(b))
                rel = compare_reliability(rows, pick(a), pick(b))
                lines.append(f"| {layout or 'uniform'} | {strategy} | {a} vs {b} | {fmt(res['median_a'])} | "
                             f"{fmt(res['median_b'])} | {res['n_a']} | {res['n_b']} | {fmt(res['u'])} | {fmt(res['p'])} "
                             f"| {rel['correct_a']}/{rel['n_a']} | {rel['correct_b']}/{rel['n_b']} | {fmt(rel['p'])} |")
    return "\n".join(lines) + "\n"


def estimate_tests(rows: list[dict], strategy: str = "dc") -> str:
    """Mann-Whitney U on the estimate errors (all replicates) of each pair of movements (figure 3)."""
    lines = ["| layout | comparison | median error A | median error B | U | p |", "|---|---|---:|---:|---:|---:|"]
    for layout in sorted({r["comms.layout"] for r in rows}, key=LAYOUTS.index):
        def errors(m, layout=layout):
            return np.array([float(r["estimate_error"]) for r in rows if r["comms.layout"] == layout
                             and r["decision.strategy"] == strategy and r["planner.movement"] == m
                             and r["estimate_error"] not in ("", None)])
        for a, b in (("rb", "cag"), ("rb", "caco"), ("cag", "caco")):
            ea, eb = errors(a), errors(b)
            if len(ea) and len(eb):
                test = mannwhitneyu(ea, eb, alternative="two-sided")
                lines.append(f"| {layout} | {a} vs {b} | {np.median(ea):.3f} | {np.median(eb):.3f} | "
                             f"{test.statistic:.0f} | {fmt(float(test.pvalue))} |")
    return "\n".join(lines) + "\n"


def fmt(x: float) -> str:
    return "-" if x != x else (f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}")


def counts(rows: list[dict]) -> str:
    return "/".join(str(sum(r["outcome"] == o for r in rows)) for o in ("correct", "incorrect", "none"))


def ablation_tests(rows: list[dict]) -> str:
    """Each variant against the baseline in every (layout, movement) cell."""
    lines = ["| variant | layout | movement | baseline c/i/n | variant c/i/n | baseline median | variant median "
             "| p (speed) | p (reliability) |", "|---|---|---|---|---|---:|---:|---:|---:|"]
    variants = list(dict.fromkeys(r["variant"] for r in rows if r["variant"] != "baseline"))
    for variant in variants:
        for layout in sorted({r["comms.layout"] for r in rows}, key=LAYOUTS.index):
            for movement in ("rb", "cag", "caco"):
                def pick(v, layout=layout, movement=movement):
                    return lambda row: row["variant"] == v and row["comms.layout"] == layout and row["planner.movement"] == movement
                base = list(filter(pick("baseline"), rows))
                var = list(filter(pick(variant), rows))
                speed = compare_speed(rows, pick("baseline"), pick(variant))
                rel = compare_reliability(rows, pick("baseline"), pick(variant))
                lines.append(f"| {variant} | {layout} | {movement} | {counts(base)} | {counts(var)} | "
                             f"{fmt(speed['median_a'])} | {fmt(speed['median_b'])} | {fmt(speed['p'])} | {fmt(rel['p'])} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "results")
    for fig in FIGURES:
        path = root / fig / "results.csv"
        if not path.is_file():
            continue
        rows = read_results_csv(path)
        print(f"## {fig}: {len(rows)} runs\n")
        print(summary_markdown(summarise(rows)))
        print(speed_tests(rows))
        if fig == "fig2":
            print("### fig3: DC estimate errors\n")
            print(estimate_tests(rows))
    path = root / "ablation" / "results.csv"
    if path.is_file():
        rows = read_results_csv(path)
        print(f"## ablation: {len(rows)} runs\n")
        print(summary_markdown(summarise(rows)))
        print(ablation_tests(rows))


if __name__ == "__main__":
    main()
