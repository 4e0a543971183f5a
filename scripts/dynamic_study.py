"""The dynamic-map study (docs/dynamic.md): traced runs for the map error over time, figures
and test statistics from the two sweeps' results.

    python scripts/dynamic_study.py traces --out results/dynamic-traces [--replicates 3]
        [--steps 3000] [--strategy dmmd] [--workers 2]
    python scripts/dynamic_study.py analyse --continuous results/dynamic-continuous \\
        --distributed results/dynamic-distributed [--traces results/dynamic-traces] \\
        --out results/dynamic-analysis

``traces`` runs, for every world, movement and way of forgetting of the sweep files in
scenarios/dynamic/ (one strategy), the first ``--replicates`` replicates with their
sweep seeds for ``--steps`` steps without stopping at consensus, and keeps each trace
(resumable: a trace already written is not run again). ``analyse`` writes into
``--out``: ``times.png`` (time to consensus of the correct replicates, with the counts
of incorrect and no-consensus replicates above each box), ``outcomes.png`` (outcome
counts), ``map_error.png`` (each run's time-mean map error), ``map_error_time.png``
(mean map error over time from the traces, when given), ``summary.md`` (per cell) and
``stats.md`` / ``stats.csv``: two-sided Mann-Whitney U on times to consensus and on map
errors, Fisher's exact test on correct counts, with Holm-adjusted p-values per family.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from swarmsim.files import write_atomic
from swarmsim.plots import LABELS as PLOT_LABELS
from swarmsim.results import RESULTS, read_results_csv
from swarmsim.summary import compare_reliability, compare_speed, summarise, summary_markdown

REPO = Path(__file__).resolve().parents[1]
SWEEPS = {"continuous": REPO / "scenarios/dynamic/study-continuous.yaml",
          "distributed": REPO / "scenarios/dynamic/study-distributed.yaml"}
WORLDS = ("continuous static", "continuous drift", "distributed static", "distributed redraw")
MOVEMENTS = ("rb", "cag", "caco")
STRATEGIES = ("dc", "dmmd")
FORGETTING = ("baseline", "gp.max_age=1000", "gp.time_scale=400")
LABELS = {**PLOT_LABELS, "baseline": "remembers", "gp.max_age=1000": "max_age 1000",
          "gp.time_scale=400": "time_scale 400"}
COLOURS = {"baseline": "tab:grey", "gp.max_age=1000": "tab:orange", "gp.time_scale=400": "tab:purple"}


# -- rows ---------------------------------------------------------------------------------------


def read_study(dirs: dict[str, Path]) -> list[dict]:
    """The rows of both sweeps, each with ``world`` ("continuous drift", ...) and ``forgetting``."""
    rows = []
    for layout, folder in dirs.items():
        for r in read_results_csv(Path(folder) / RESULTS):
            rows.append({**r, "world": f"{layout} {r['dynamics.kind']}", "forgetting": r["variant"]})
    return rows


def _number(text) -> float | None:
    try:
        x = float(text)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _where(**match):
    return lambda r: all(r[k] == v for k, v in match.items())


# -- statistics -----------------------------------------------------------------------------


def _map_error_test(rows, a, b) -> dict:
    ea = [e for e in (_number(r["map_error"]) for r in rows if a(r)) if e is not None]
    eb = [e for e in (_number(r["map_error"]) for r in rows if b(r)) if e is not None]
    out = {"median_a": float(np.median(ea)) if ea else math.nan, "median_b": float(np.median(eb)) if eb else math.nan,
           "p": math.nan}
    if ea and eb:
        out["p"] = float(mannwhitneyu(ea, eb, alternative="two-sided").pvalue)
    return out


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values (NaN stays NaN)."""
    finite = sorted((p, i) for i, p in enumerate(pvalues) if not math.isnan(p))
    out = [math.nan] * len(pvalues)
    running = 0.0
    for rank, (p, i) in enumerate(finite):
        running = max(running, min(1.0, (len(finite) - rank) * p))
        out[i] = running
    return out


def comparisons(rows: list[dict]) -> list[dict]:
    """Every test of docs/dynamic.md, in three families: awareness, cost of motion, forgetting."""
    tests = []

    def add(family, what, a, b):
        speed, rel, err = compare_speed(rows, a, b), compare_reliability(rows, a, b), _map_error_test(rows, a, b)
        tests.append({"family": family, "comparison": what,
                      "n_correct_a": speed["n_a"], "n_correct_b": speed["n_b"],
                      "median_steps_a": speed["median_a"], "median_steps_b": speed["median_b"], "p_speed": speed["p"],
                      "correct_a": f"{rel['correct_a']}/{rel['n_a']}", "correct_b": f"{rel['correct_b']}/{rel['n_b']}",
                      "p_correct": rel["p"], "map_error_a": err["median_a"], "map_error_b": err["median_b"],
                      "p_map_error": err["p"]})

    for world in WORLDS:
        for s in STRATEGIES:
            for f in FORGETTING:
                for m in ("cag", "caco"):
                    add("awareness", f"{world}, {LABELS[s]}, {LABELS[f]}: {LABELS[m]} vs RB",
                        _where(world=world, **{"decision.strategy": s, "planner.movement": m}, forgetting=f),
                        _where(world=world, **{"decision.strategy": s, "planner.movement": "rb"}, forgetting=f))
    for layout, kind in (("continuous", "drift"), ("distributed", "redraw")):
        for s in STRATEGIES:
            for m in MOVEMENTS:
                add("motion", f"{layout}, {LABELS[s]}, {LABELS[m]}: {kind} vs static",
                    _where(world=f"{layout} {kind}", **{"decision.strategy": s, "planner.movement": m},
                           forgetting="baseline"),
                    _where(world=f"{layout} static", **{"decision.strategy": s, "planner.movement": m},
                           forgetting="baseline"))
    for world in WORLDS:
        for s in STRATEGIES:
            for m in MOVEMENTS:
                for f in FORGETTING[1:]:
                    add("forgetting", f"{world}, {LABELS[s]}, {LABELS[m]}: {LABELS[f]} vs remembers",
                        _where(world=world, **{"decision.strategy": s, "planner.movement": m}, forgetting=f),
                        _where(world=world, **{"decision.strategy": s, "planner.movement": m}, forgetting="baseline"))
    for family in ("awareness", "motion", "forgetting"):
        group = [t for t in tests if t["family"] == family]
        for key in ("p_speed", "p_correct", "p_map_error"):
            for t, adjusted in zip(group, holm([t[key] for t in group]), strict=True):
                t[key + "_holm"] = adjusted
    return tests


def _fmt(value) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        if abs(value) < 1:
            return f"{value:.3g}"
        return f"{value:.0f}"
    return str(value)


def stats_markdown(tests: list[dict]) -> str:
    cols = ["comparison", "median_steps_a", "median_steps_b", "p_speed_holm", "correct_a", "correct_b",
            "p_correct_holm", "map_error_a", "map_error_b", "p_map_error_holm"]
    out = ["# Dynamic maps: tests (two-sided; Holm-adjusted within each family; a = first named, b = second)", ""]
    for family in ("awareness", "motion", "forgetting"):
        out += [f"## {family}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        out += ["| " + " | ".join(_fmt(t[c]) for c in cols) + " |" for t in tests if t["family"] == family]
        out.append("")
    return "\n".join(out)


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


# -- figures --------------------------------------------------------------------------------


def _figure(rows_of_panels: int, cols: int, height: float = 2.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * cols, height * rows_of_panels), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows_of_panels, cols, squeeze=False)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=140)
    return buf.getvalue()


def box_figure(rows: list[dict], value_of, ylabel: str, title: str, counts: bool) -> bytes:
    """Worlds down, strategies across; movements on x, one box per way of forgetting."""
    fig, axes = _figure(len(WORLDS), len(STRATEGIES))
    width = 0.8 / len(FORGETTING)
    for wi, world in enumerate(WORLDS):
        for si, s in enumerate(STRATEGIES):
            ax = axes[wi, si]
            for xi, m in enumerate(MOVEMENTS):
                for fi, f in enumerate(FORGETTING):
                    group = [r for r in rows if r["world"] == world and r["decision.strategy"] == s
                             and r["planner.movement"] == m and r["forgetting"] == f]
                    p = xi + (fi - 1) * width
                    values = [v for v in map(value_of, group) if v is not None]
                    if values:
                        box = ax.boxplot(values, positions=[p], widths=width * 0.85, patch_artist=True,
                                         manage_ticks=False, medianprops={"color": "black"},
                                         flierprops={"marker": ".", "markersize": 3})
                        box["boxes"][0].set_facecolor(COLOURS[f])
                    if counts and group:
                        bad = sum(r["outcome"] == "incorrect" for r in group)
                        none = sum(r["outcome"] == "none" for r in group)
                        ax.text(p, 1.0, f"{bad}\n{none}", transform=ax.get_xaxis_transform(), ha="center",
                                va="bottom", fontsize=6, linespacing=1.0)
            ax.set_xticks(range(len(MOVEMENTS)), [LABELS[m] for m in MOVEMENTS])
            ax.set_title(f"{world}, {LABELS[s]}", fontsize=9, pad=18 if counts else 6)
            ax.set_ylabel(ylabel if si == 0 else "")
            ax.grid(axis="y", alpha=0.3)
    _legend(fig, "above each box: incorrect / no consensus" if counts else "")
    fig.suptitle(title, fontsize=10)
    return _png(fig)


def _legend(fig, note: str) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=COLOURS[f], label=LABELS[f]) for f in FORGETTING]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8,
               title=note or None, title_fontsize=7)


def outcomes_figure(rows: list[dict]) -> bytes:
    fig, axes = _figure(len(WORLDS), len(STRATEGIES))
    shades = {"correct": "tab:green", "incorrect": "tab:red", "none": "lightgrey", "error": "black"}
    for wi, world in enumerate(WORLDS):
        for si, s in enumerate(STRATEGIES):
            ax = axes[wi, si]
            labels = []
            for k, (m, f) in enumerate((m, f) for m in MOVEMENTS for f in FORGETTING):
                group = [r for r in rows if r["world"] == world and r["decision.strategy"] == s
                         and r["planner.movement"] == m and r["forgetting"] == f]
                bottom = 0
                for outcome, colour in shades.items():
                    n = sum(r["outcome"] == outcome for r in group)
                    ax.bar(k, n, bottom=bottom, color=colour, width=0.8)
                    bottom += n
                labels.append(f"{LABELS[m]}\n{LABELS[f].split()[0]}")
            ax.set_xticks(range(len(labels)), labels, fontsize=5)
            ax.set_title(f"{world}, {LABELS[s]}", fontsize=9)
            ax.set_ylabel("replicates" if si == 0 else "")
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(facecolor=c, label=o) for o, c in shades.items()], loc="outside lower center",
               ncol=4, fontsize=8)
    fig.suptitle("Outcomes per cell", fontsize=10)
    return _png(fig)


def map_error_time_figure(traces: Path, strategy: str, bin_steps: int = 100) -> bytes:
    fig, axes = _figure(1, len(WORLDS), height=3.2)
    styles = {"baseline": "-", "gp.max_age=1000": "--", "gp.time_scale=400": ":"}
    colours = {"rb": "tab:grey", "cag": "tab:blue", "caco": "tab:red"}
    for wi, world in enumerate(WORLDS):
        ax = axes[0, wi]
        for m in MOVEMENTS:
            for f in FORGETTING:
                series = []
                for path in sorted(traces.glob(f"{_trace_stem(world, strategy, m, f)}-r*.csv")):
                    t, e = [], []
                    for r in read_results_csv(path):
                        if r["map_error"] != "":
                            t.append(int(r["t"]))
                            e.append(float(r["map_error"]))
                    series.append((np.array(t), np.array(e)))
                if not series:
                    continue
                top = min(s[0].max() for s in series)
                edges = np.arange(0, top + bin_steps, bin_steps)
                binned = [[e[(t >= lo) & (t < lo + bin_steps)].mean() for lo in edges[:-1]] for t, e in series]
                ax.plot(edges[:-1] + bin_steps / 2, np.nanmean(binned, axis=0), color=colours[m],
                        linestyle=styles[f], linewidth=1.2, label=f"{LABELS[m]}, {LABELS[f]}")
        ax.set_title(world, fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("map error" if wi == 0 else "")
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=7)
    fig.suptitle(f"Mean |GP mean - q_c| at the robots' cells over time ({LABELS[strategy]}, "
                 f"mean of {bin_steps}-step bins over the traced replicates)", fontsize=10)
    return _png(fig)


# -- traces ---------------------------------------------------------------------------------


def _trace_stem(world: str, strategy: str, movement: str, forgetting: str) -> str:
    return "-".join([*world.split(), strategy, movement, forgetting.replace("gp.", "").replace("=", "")])


def _trace_task(task) -> str:
    from swarmsim.files import write_trace_csv
    from swarmsim.row import run_once
    from swarmsim.scenario import scenario_from_dict

    scenario_dict, seed, path = task
    _, trace = run_once(scenario_from_dict(scenario_dict), seed, record_trace=True)
    write_trace_csv(path, trace)
    return str(path)


def trace_tasks(out: Path, replicates: int, steps: int, strategy: str) -> list[tuple]:
    from swarmsim.rng import replicate_seed
    from swarmsim.sweep import load_sweep, sweep_plan

    tasks = []
    for layout, sweep_file in SWEEPS.items():
        plan = sweep_plan(load_sweep(sweep_file))
        for cell in plan.cells:
            sc = cell.scenario
            if sc["decision"]["strategy"] != strategy:
                continue
            world = f"{layout} {sc['dynamics']['kind']}"
            stem = _trace_stem(world, strategy, sc["planner"]["movement"], cell.columns["variant"])
            scenario = {**sc, "run": {**sc["run"], "max_steps": steps, "stop_at_consensus": False}}
            for i in range(replicates):
                path = out / f"{stem}-r{i}.csv"
                if not path.exists():
                    tasks.append((scenario, replicate_seed(plan.root_seed, i), path))
    return tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("traces", help="traced runs for the map error over time")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--replicates", type=int, default=3)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--strategy", choices=STRATEGIES, default="dmmd")
    p.add_argument("--workers", type=int, default=2)
    p = sub.add_parser("analyse", help="figures and statistics from the sweeps' results")
    p.add_argument("--continuous", type=Path, required=True, help="results of study-continuous.yaml")
    p.add_argument("--distributed", type=Path, required=True, help="results of study-distributed.yaml")
    p.add_argument("--traces", type=Path, default=None, help="output of the traces command")
    p.add_argument("--strategy", choices=STRATEGIES, default="dmmd", help="strategy of the traces")
    p.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.command == "traces":
        tasks = trace_tasks(args.out, args.replicates, args.steps, args.strategy)
        print(f"{len(tasks)} traced runs to do")
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for path in pool.map(_trace_task, tasks):
                print(path, flush=True)
        return
    rows = read_study({"continuous": args.continuous, "distributed": args.distributed})
    keys = ["world", "decision.strategy", "planner.movement", "forgetting"]
    summary = summarise(rows, keys)
    for s in summary:
        errors = [_number(r["map_error"]) for r in rows if all(r[k] == s[k] for k in keys)]
        s["median_map_error"] = float(np.median([e for e in errors if e is not None] or [math.nan]))
    outputs = {
        "summary.md": "# Dynamic maps: per cell\n\n" + summary_markdown(summary),
        "times.png": box_figure(rows, lambda r: _number(r["consensus_step"]) if r["outcome"] == "correct" else None,
                                "steps to consensus (correct)", "Time to consensus", counts=True),
        "outcomes.png": outcomes_figure(rows),
        "map_error.png": box_figure(rows, lambda r: _number(r["map_error"]), "map error (time-mean)",
                                    "Map error: |GP mean - q_c| at the robot's cell, mean over the run", counts=False),
    }
    tests = comparisons(rows)
    outputs["stats.md"] = stats_markdown(tests)
    outputs["stats.csv"] = _csv(tests)
    if args.traces is not None:
        outputs["map_error_time.png"] = map_error_time_figure(args.traces, args.strategy)
    for name, data in outputs.items():
        write_atomic(args.out / name, data)
        print(args.out / name)


if __name__ == "__main__":
    main()
