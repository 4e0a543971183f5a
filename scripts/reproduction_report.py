"""Print the tables and tests of docs/reproduction.md from sweep results.

    python scripts/reproduction_report.py results [SECTION ...]

SECTION is any of ``claims``, ``figures``, ``readings``, ``ablation``, ``patch-size``
(default: all). The folders are what these commands write (missing ones are skipped):

    swarmsim sweep scenarios/paper/FIG.yaml --out results/FIG              # FIG = fig2, fig4a, fig4b
    swarmsim sweep scenarios/paper/FIG.yaml --out results/FIG-printed \\
        --set radio.empty_observation=skip --set planner.explore_reward=certainty --set mfdm.vote=belief
    swarmsim sweep scenarios/paper/readings.yaml --out results/readings
    swarmsim sweep scenarios/paper/ablation.yaml --out results/ablation
    swarmsim sweep scenarios/paper/patch-size.yaml --out results/patch-size

Speed is tested with a two-sided Mann-Whitney U test on the correct replicates' times
to consensus, reliability with a two-sided Fisher exact test on the counts of correct
replicates, estimates with a Mann-Whitney U test on the runs' estimate errors.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from swarmsim.outcomes import count_outcomes
from swarmsim.results import read_results_csv
from swarmsim.summary import (
    compare_reliability,
    compare_speed,
    correct_times,
    summarise,
    summary_markdown,
)

FIGURES = ("fig2", "fig4a", "fig4b")
READINGS = {"described": "", "printed": "-printed"}
LAYOUTS = ("continuous", "distributed", "uniform")
STRATEGIES = ("dc", "dmmd", "mfdm")
MOVEMENTS = ("rb", "cag", "caco")
PAIRS = (("rb", "cag"), ("rb", "caco"), ("cag", "caco"))
DIAGNOSTICS = ("mean_neighbours", "mean_neighbours_e", "mean_neighbours_d", "denied_fraction_e",
               "denied_fraction_d", "largest_cluster", "coverage")

Pick = Callable[[dict], bool]


def fmt(x: float) -> str:
    return "-" if x != x else (f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}")


def load(root: Path, name: str) -> list[dict] | None:
    path = root / name / "results.csv"
    return read_results_csv(path) if path.is_file() else None


def where(**keys: str) -> Pick:
    """Rows whose columns (dots written as __) have the given values; layout 'uniform' matches
    rows without a layout column."""
    def pick(row: dict) -> bool:
        for key, value in keys.items():
            column = key.replace("__", ".")
            if row.get(column, "uniform" if column == "comms.layout" else None) != value:
                return False
        return True
    return pick


def layouts_of(rows: list[dict]) -> list[str]:
    found = {r.get("comms.layout", "uniform") for r in rows}
    return [layout for layout in LAYOUTS if layout in found]


def counts(rows: list[dict], pick: Pick) -> str:
    chosen = [r for r in rows if pick(r)]
    c = count_outcomes(chosen)
    return "/".join(str(c[o]) for o in ("correct", "incorrect", "none"))


def median_time(rows: list[dict], pick: Pick) -> float:
    times = correct_times(r for r in rows if pick(r))
    return float(np.median(times)) if len(times) else float("nan")


def speed_tests(rows: list[dict]) -> str:
    lines = ["| layout | strategy | comparison | median A | median B | n A | n B | U | p (speed) "
             "| correct A | correct B | p (reliability) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for layout in layouts_of(rows):
        for strategy in STRATEGIES:
            for a, b in PAIRS:
                pa = where(comms__layout=layout, decision__strategy=strategy, planner__movement=a)
                pb = where(comms__layout=layout, decision__strategy=strategy, planner__movement=b)
                res, rel = compare_speed(rows, pa, pb), compare_reliability(rows, pa, pb)
                lines.append(f"| {layout} | {strategy} | {a} vs {b} | {fmt(res['median_a'])} | "
                             f"{fmt(res['median_b'])} | {res['n_a']} | {res['n_b']} | {fmt(res['u'])} | "
                             f"{fmt(res['p'])} | {rel['correct_a']}/{rel['n_a']} | {rel['correct_b']}/{rel['n_b']} "
                             f"| {fmt(rel['p'])} |")
    return "\n".join(lines) + "\n"


def diagnostics_table(rows: list[dict]) -> str:
    """Medians over replicates of the mechanism diagnostics, per cell."""
    head = "| layout | strategy | movement | " + " | ".join(DIAGNOSTICS) + " |"
    lines = [head, "|---|---|---|" + "---:|" * len(DIAGNOSTICS)]
    for layout in layouts_of(rows):
        for strategy in STRATEGIES:
            for movement in MOVEMENTS:
                chosen = [r for r in rows if where(comms__layout=layout, decision__strategy=strategy,
                                                   planner__movement=movement)(r)]
                if not chosen:
                    continue
                values = []
                for key in DIAGNOSTICS:
                    xs = [float(r[key]) for r in chosen if r.get(key) not in ("", None)]
                    values.append(f"{np.median(xs):.3f}" if xs else "-")
                lines.append(f"| {layout} | {strategy} | {movement} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"


def estimate_tests(rows: list[dict], strategy: str = "dc") -> str:
    """Mann-Whitney U on the estimate errors (all replicates) of each pair of movements (figure 3)."""
    lines = ["| layout | comparison | median error A | median error B | U | p |", "|---|---|---:|---:|---:|---:|"]
    for layout in layouts_of(rows):
        def errors(m, layout=layout):
            return np.array([float(r["estimate_error"]) for r in rows if where(
                comms__layout=layout, decision__strategy=strategy, planner__movement=m)(r)
                and r["estimate_error"] not in ("", None)])
        for a, b in PAIRS:
            ea, eb = errors(a), errors(b)
            if len(ea) and len(eb):
                test = mannwhitneyu(ea, eb, alternative="two-sided")
                lines.append(f"| {layout} | {a} vs {b} | {np.median(ea):.3f} | {np.median(eb):.3f} | "
                             f"{test.statistic:.0f} | {fmt(float(test.pvalue))} |")
    return "\n".join(lines) + "\n"


def _ratio_line(rows: list[dict], layout: str, strategy: str, movement: str) -> str:
    rb = where(comms__layout=layout, decision__strategy=strategy, planner__movement="rb")
    ca = where(comms__layout=layout, decision__strategy=strategy, planner__movement=movement)
    res, rel = compare_speed(rows, rb, ca), compare_reliability(rows, rb, ca)
    ratio = res["median_a"] / res["median_b"] if res["median_b"] == res["median_b"] else float("nan")
    return (f"{strategy}/{layout[:4]}: {fmt(res['median_a'])} vs {fmt(res['median_b'])} "
            f"({fmt(ratio)}x, p {fmt(res['p'])}; correct {rel['correct_a']} vs {rel['correct_b']})")


def claim_numbers(fig2: list[dict] | None, fig4a: list[dict] | None, fig4b: list[dict] | None) -> str:
    """The numbers behind each of the paper's claims (the verdicts are written by hand)."""
    out = []
    if fig2:
        for movement in ("cag", "caco"):
            out.append(f"1/2 {movement} vs rb (median rb vs {movement}, speed-up): " + "; ".join(
                _ratio_line(fig2, layout, s, movement) for layout in layouts_of(fig2) for s in STRATEGIES))
        out.append("2 fastest movement per cell: " + "; ".join(
            f"{s}/{layout[:4]}: " + min(MOVEMENTS, key=lambda m, s=s, layout=layout: (
                median_time(fig2, where(comms__layout=layout, decision__strategy=s, planner__movement=m))
                if correct_times(r for r in fig2 if where(comms__layout=layout, decision__strategy=s,
                                                          planner__movement=m)(r)).size else float("inf")))
            for layout in layouts_of(fig2) for s in STRATEGIES))
        out.append("3 continuous dmmd c/i/n: cag " + counts(fig2, where(
            comms__layout="continuous", decision__strategy="dmmd", planner__movement="cag")) + ", caco " +
            counts(fig2, where(comms__layout="continuous", decision__strategy="dmmd", planner__movement="caco")))
        rb = [r for r in fig2 if r["planner.movement"] == "rb"]
        out.append(f"4 rb no consensus: {sum(r['outcome'] == 'none' for r in rb)} of {len(rb)} "
                   f"(incorrect {sum(r['outcome'] == 'incorrect' for r in rb)})")
        out.append("5 cag + dc c/i/n: " + ", ".join(
            f"{layout}: " + counts(fig2, where(comms__layout=layout, decision__strategy="dc", planner__movement="cag"))
            for layout in layouts_of(fig2)))
        out.append("6 caco + dc c/i/n: " + ", ".join(
            f"{layout}: " + counts(fig2, where(comms__layout=layout, decision__strategy="dc", planner__movement="caco"))
            for layout in layouts_of(fig2)))
        out.append("7/8 dc estimate errors: see the figure 3 table")
    if fig4a:
        for movement in ("cag", "caco"):
            parts = []
            for s in STRATEGIES:
                line = _ratio_line(fig4a, "uniform", s, movement)
                iq = [np.percentile(correct_times(r for r in fig4a if where(
                    decision__strategy=s, planner__movement=m)(r)), [25, 75]) if correct_times(
                    r for r in fig4a if where(decision__strategy=s, planner__movement=m)(r)).size else
                    (float("nan"),) * 2 for m in ("rb", movement)]
                parts.append(f"{line}, IQR rb {fmt(iq[0][0])}-{fmt(iq[0][1])} vs {fmt(iq[1][0])}-{fmt(iq[1][1])}")
            out.append(f"9 fig4a {movement} vs rb: " + "; ".join(parts))
    if fig4b:
        for movement in ("cag", "caco"):
            out.append(f"10 fig4b {movement} vs rb: " + "; ".join(
                _ratio_line(fig4b, layout, s, movement) for layout in layouts_of(fig4b) for s in STRATEGIES))
        out.append("10 fig4b mfdm c/i/n: " + "; ".join(
            f"{layout} {m}: " + counts(fig4b, where(comms__layout=layout, decision__strategy="mfdm", planner__movement=m))
            for layout in layouts_of(fig4b) for m in MOVEMENTS))
        out.append("11 fig4b mfdm cag distributed c/i/n: " + counts(fig4b, where(
            comms__layout="distributed", decision__strategy="mfdm", planner__movement="cag")))
    return "\n".join(f"- {line}" for line in out) + "\n"


def versus(a_rows: list[dict], b_rows: list[dict]) -> tuple[dict, dict]:
    """Speed and reliability tests between two lists of rows (from different result folders)."""
    rows = [{**r, "_group": "a"} for r in a_rows] + [{**r, "_group": "b"} for r in b_rows]
    return compare_speed(rows, where(_group="a"), where(_group="b")), \
        compare_reliability(rows, where(_group="a"), where(_group="b"))


def readings_tests(readings: list[dict], fig2: list[dict] | None) -> str:
    """Each reading's CA-G / CA-Co cells against figure 2's RB cell on the same seeds (replicates 0-9)."""
    n = len({r["replicate"] for r in readings})
    rb_rows = [r for r in (fig2 or []) if r["planner.movement"] == "rb" and int(r["replicate"]) < n]
    lines = ["| empty_observation | explore_reward | layout | strategy | movement | c/i/n | median | RB c/i/n "
             "| RB median | speed-up | p (speed) | p (reliability) |",
             "|---|---|---|---|---|---|---:|---|---:|---:|---:|---:|"]
    for empty in ("zero", "skip"):
        for reward in ("uncertainty", "certainty"):
            for layout in ("continuous", "distributed"):
                for strategy in STRATEGIES:
                    rb = where(comms__layout=layout, decision__strategy=strategy)
                    for movement in ("cag", "caco"):
                        ca = where(radio__empty_observation=empty, planner__explore_reward=reward,
                                   comms__layout=layout, decision__strategy=strategy, planner__movement=movement)
                        mine = [r for r in readings if ca(r)]
                        res, rel = versus([r for r in rb_rows if rb(r)], mine)
                        ratio = res["median_a"] / res["median_b"] if res["n_b"] else float("nan")
                        lines.append(f"| {empty} | {reward} | {layout} | {strategy} | {movement} | "
                                     f"{counts(mine, lambda r: True)} | {fmt(res['median_b'])} | "
                                     f"{counts(rb_rows, rb)} | {fmt(res['median_a'])} | {fmt(ratio)} | "
                                     f"{fmt(res['p'])} | {fmt(rel['p'])} |")
    return "\n".join(lines) + "\n"


def readings_overview(readings: list[dict]) -> str:
    """Per reading: converged CA runs, correct runs and median time over all its CA cells."""
    lines = ["| empty_observation | explore_reward | correct | incorrect | none | median time (correct) "
             "| neighbours in D | denied (E) | largest cluster |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for empty in ("zero", "skip"):
        for reward in ("uncertainty", "certainty"):
            mine = [r for r in readings if where(radio__empty_observation=empty, planner__explore_reward=reward)(r)]
            if not mine:
                continue
            c = count_outcomes(mine)
            med = {k: np.median([float(r[k]) for r in mine if r.get(k) not in ("", None)])
                   for k in ("mean_neighbours_d", "denied_fraction_e", "largest_cluster")}
            lines.append(f"| {empty} | {reward} | {c['correct']} | {c['incorrect']} | {c['none']} | "
                         f"{fmt(median_time(mine, lambda r: True))} | {med['mean_neighbours_d']:.2f} | "
                         f"{med['denied_fraction_e']:.2f} | {med['largest_cluster']:.3f} |")
    return "\n".join(lines) + "\n"


def ablation_tests(rows: list[dict]) -> str:
    """Each variant against the baseline in every (layout, strategy, movement) cell."""
    lines = ["| variant | layout | strategy | movement | baseline c/i/n | variant c/i/n | baseline median "
             "| variant median | p (speed) | p (reliability) |", "|---|---|---|---|---|---|---:|---:|---:|---:|"]
    variants = list(dict.fromkeys(r["variant"] for r in rows if r["variant"] != "baseline"))
    strategies = [s for s in STRATEGIES if any(r["decision.strategy"] == s for r in rows)]
    for variant in variants:
        for layout in layouts_of(rows):
            for strategy in strategies:
                for movement in MOVEMENTS:
                    def pick(v, layout=layout, strategy=strategy, movement=movement):
                        return where(variant=v, comms__layout=layout, decision__strategy=strategy,
                                     planner__movement=movement)
                    speed = compare_speed(rows, pick("baseline"), pick(variant))
                    rel = compare_reliability(rows, pick("baseline"), pick(variant))
                    lines.append(f"| {variant} | {layout} | {strategy} | {movement} | "
                                 f"{counts(rows, pick('baseline'))} | {counts(rows, pick(variant))} | "
                                 f"{fmt(speed['median_a'])} | {fmt(speed['median_b'])} | {fmt(speed['p'])} | "
                                 f"{fmt(rel['p'])} |")
    return "\n".join(lines) + "\n"


def patch_size_tests(rows: list[dict]) -> str:
    """Per patch size and strategy: each CA planner against RB."""
    lines = ["| patch_size | strategy | movement | c/i/n | median | RB c/i/n | RB median | speed-up | p (speed) "
             "| p (reliability) | neighbours in D | RB neighbours in D |",
             "|---:|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    sizes = sorted({int(r["comms.patch_size"]) for r in rows})
    for size in sizes:
        for strategy in STRATEGIES:
            rb = where(comms__patch_size=str(size), decision__strategy=strategy, planner__movement="rb")
            for movement in ("cag", "caco"):
                ca = where(comms__patch_size=str(size), decision__strategy=strategy, planner__movement=movement)
                res, rel = compare_speed(rows, rb, ca), compare_reliability(rows, rb, ca)
                ratio = res["median_a"] / res["median_b"] if res["n_b"] else float("nan")
                nd = [np.median([float(r["mean_neighbours_d"]) for r in rows if p(r)]) for p in (ca, rb)]
                lines.append(f"| {size} | {strategy} | {movement} | {counts(rows, ca)} | {fmt(res['median_b'])} | "
                             f"{counts(rows, rb)} | {fmt(res['median_a'])} | {fmt(ratio)} | {fmt(res['p'])} | "
                             f"{fmt(rel['p'])} | {nd[0]:.2f} | {nd[1]:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "results")
    sections = set(sys.argv[2:]) or {"claims", "figures", "readings", "ablation", "patch-size"}
    for reading, suffix in READINGS.items():
        figs = {fig: load(root, fig + suffix) for fig in FIGURES}
        if "claims" in sections and any(figs.values()):
            print(f"## claims, {reading} reading\n")
            print(claim_numbers(figs["fig2"], figs["fig4a"], figs["fig4b"]))
        if "figures" in sections:
            for fig, rows in figs.items():
                if not rows:
                    continue
                print(f"## {fig}, {reading} reading: {len(rows)} runs\n")
                print(summary_markdown(summarise(rows)))
                print(speed_tests(rows))
                print(diagnostics_table(rows))
                if fig == "fig2":
                    print(f"### fig3, {reading} reading: DC estimate errors\n")
                    print(estimate_tests(rows))
    readings = load(root, "readings")
    if "readings" in sections and readings:
        print(f"## readings: {len(readings)} runs\n")
        print(readings_overview(readings))
        print(readings_tests(readings, load(root, "fig2")))
    ablation = load(root, "ablation")
    if "ablation" in sections and ablation:
        print(f"## ablation: {len(ablation)} runs\n")
        print(summary_markdown(summarise(ablation)))
        print(ablation_tests(ablation))
    patch = load(root, "patch-size")
    if "patch-size" in sections and patch:
        print(f"## patch-size: {len(patch)} runs\n")
        print(patch_size_tests(patch))


if __name__ == "__main__":
    main()
