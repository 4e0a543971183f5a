"""Print the tables and tests of docs/reproduction.md from sweep results.

    python scripts/reproduction_report.py results      # results/fig2, results/fig4a, results/fig4b

Each figure's folder is what ``swarmsim sweep scenarios/paper/FIG.yaml --out results/FIG``
writes; missing folders are skipped. Speed claims are tested with a two-sided
Mann-Whitney U test on the correct replicates' times to consensus.
"""

from __future__ import annotations

import sys
from pathlib import Path

from swarmsim.batch import read_results_csv
from swarmsim.summary import compare_speed, summarise, summary_markdown

FIGURES = ("fig2", "fig4a", "fig4b")
LAYOUTS = ("continuous", "distributed", "uniform")


def speed_tests(rows: list[dict]) -> str:
    lines = ["| layout | strategy | comparison | median A | median B | n A | n B | U | p |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    layouts = sorted({r["comms.layout"] for r in rows} & set(LAYOUTS), key=LAYOUTS.index) if rows and "comms.layout" in rows[0] else [None]
    for layout in layouts:
        for strategy in ("dc", "dmmd", "mfdm"):
            for a, b in (("rb", "cag"), ("rb", "caco"), ("cag", "caco")):
                def pick(m, layout=layout, strategy=strategy):
                    return lambda r: (layout is None or r["comms.layout"] == layout) and \
                        r["decision.strategy"] == strategy and r["planner.movement"] == m
                res = compare_speed(rows, pick(a), pick(b))
                fmt = lambda x: "-" if x != x else (f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}")  # noqa: E731
                lines.append(f"| {layout or 'uniform'} | {strategy} | {a} vs {b} | {fmt(res['median_a'])} | "
                             f"{fmt(res['median_b'])} | {res['n_a']} | {res['n_b']} | {fmt(res['u'])} | {fmt(res['p'])} |")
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


if __name__ == "__main__":
    main()
