"""Print the tables of docs/tuning.md from a tune folder.

    python scripts/tuning_report.py DIR [--top K]

DIR is what ``swarmsim tune STUDY --out DIR`` writes (and ``swarmsim tune --validate
DIR`` adds ``DIR/validation/``). Sections: progress and what racing and the cache saved;
the Pareto front; the cells that cap the worst speed-up of the best trials; parameter
importances (Optuna's fANOVA); what each important parameter does to the mechanism
diagnostics (Spearman correlation over the complete trials of the parameter with the
cell-mean diagnostic, per movement); and the validation report when there is one.
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

from scipy.stats import spearmanr

from swarmsim.runcache import RunCache, run_key
from swarmsim.tune import RUNS_DB, trial_cells
from swarmsim.tuneio import cell_label, import_optuna, open_storage, read_study, study_name
from swarmsim.tuneplots import importances

DIAGNOSTICS = ("mean_neighbours_e", "mean_neighbours_d", "denied_fraction_e", "denied_fraction_d",
               "largest_cluster", "coverage", "map_error")


def fmt(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"
    return str(x)


def table(columns: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def trial_rows(spec, cache: RunCache, params: dict) -> list[list[dict]]:
    """Each cell's cached rows of a trial (replicates 0..R-1)."""
    out = []
    for resolved, _ in trial_cells(spec, params):
        rows = [cache.get(run_key(resolved, spec.seed, r)) for r in range(spec.replicates)]
        out.append([r for r in rows if r is not None])
    return out


def race_check(spec, names: list[str], complete: list, pruned: list) -> str:
    """How far a complete trial's objectives moved after its first block, against the pruned trials.

    Racing judges a trial on its first blocks; if no complete trial ever gained more than a
    factor g on an objective between its first block and its end, a pruned trial whose first
    block was v would, by the same, have ended at most near v * g.
    """
    lines = [f"## Racing check\n\nFirst block ({spec.race.block} replicates) against the end "
             f"({spec.replicates}) of the {len(complete)} complete trials, and the pruned trials' first blocks.\n"]
    rows = []
    for i, (name, obj) in enumerate(zip(names, spec.objectives, strict=True)):
        pairs = [(t.user_attrs["race"][0][i], t.values[i]) for t in complete
                 if (t.user_attrs.get("race") or [None])[0] is not None]
        firsts = [t.user_attrs["race"][0][i] for t in pruned if (t.user_attrs.get("race") or [None])[0] is not None]
        if not pairs or not firsts:
            continue
        gains = [obj.sign * (end - first) for first, end in pairs]
        ratios = [end / first for first, end in pairs if first > 0]
        best_first = max(firsts, key=lambda v: obj.sign * v)
        rows.append([name, max(gains), max(ratios) if ratios else math.nan,
                     spearmanr(*zip(*pairs, strict=True)).statistic if len(pairs) > 3 else math.nan,
                     best_first, best_first + obj.sign * max(gains)])
    lines.append(table(["objective", "largest gain after block 1", "largest end/first ratio",
                        "rho(first, end)", "best pruned first block", "its end at the largest gain"], rows))
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--top", type=int, default=4, help="parameters in the diagnostics table")
    args = parser.parse_args()
    spec, manifest = read_study(args.dir)
    optuna = import_optuna()
    states = optuna.trial.TrialState
    study = optuna.load_study(study_name=manifest.get("study_name") or study_name(spec),
                              storage=open_storage(manifest.get("storage"), args.dir))
    trials = study.get_trials(deepcopy=False)
    grid = spec.grid()
    labels = [cell_label(c) for c in grid]
    by_state = {s.name: sum(t.state == s for t in trials) for s in states}
    block = spec.race.block if spec.race else spec.replicates
    blocks = math.ceil(spec.replicates / block)
    pruned = [t for t in trials if t.state == states.PRUNED and "dominated" in (t.user_attrs.get("pruned") or "")]
    saved = sum((blocks - len(t.user_attrs.get("race") or [])) * block * len(grid) for t in pruned)
    cache = RunCache(args.dir / RUNS_DB)
    print(f"## Progress\n\n{len(trials)} trials: " + ", ".join(f"{k.lower()} {v}" for k, v in by_state.items() if v)
          + f"; {len(cache)} distinct runs cached; racing pruned {len(pruned)} trials, saving {saved} runs "
          f"({saved / max(1, saved + len(cache)):.0%} of the runs a study without racing would have made).\n")

    complete = [t for t in trials if t.state == states.COMPLETE]
    names = [o.name for o in spec.objectives]
    if spec.race and complete and pruned:
        print(race_check(spec, names, complete, pruned))
    front = sorted(study.best_trials, key=lambda t: -t.values[0]) if complete else []
    print("## Pareto front\n")
    print(table(["trial", *names, *spec.search], [[t.number, *t.values, *(t.params[k] for k in spec.search)]
                                                  for t in front]))
    if "speedup_min" in names:
        i = names.index("speedup_min")
        best = max(complete, key=lambda t: t.values[i])
        reach = sum(t.values[i] >= 3 for t in complete)
        print(f"Best worst-cell speed-up: {best.values[i]:.2f} (trial {best.number}); "
              f"trials with every CA cell >= 3x: {reach} of {len(complete)}.\n")
        obj = spec.objectives[i]
        print("### Per-cell speed-up of the best trials (search seeds)\n")
        rows = []
        for t in sorted(complete, key=lambda t: -t.values[i])[:5]:
            cells = t.user_attrs.get("cells") or []
            speed = [cells[obj.baseline_of(grid, c)]["median_steps"] / max(cells[c]["median_steps"], 1.0)
                     for c in obj.selected(grid)]
            rows.append([t.number, *speed])
        print(table(["trial", *(labels[c] for c in obj.selected(grid))], rows))

    print("## Parameter importances (fANOVA)\n")
    imps = importances(spec, study)
    print(table(["parameter", *names], [[k, *(imp.get(k, math.nan) for imp in imps)] for k in spec.search]))

    ranked = sorted(spec.search, key=lambda k: -max(imp.get(k, 0.0) for imp in imps))[:args.top]
    movements = sorted({c.get("planner.movement") for c in grid if "planner.movement" in c})
    print("## Important parameters and the mechanism diagnostics\n\nSpearman rho over the complete trials "
          "between the parameter and the mean of each diagnostic over that movement's cells.\n")
    numeric = [k for k in ranked if spec.search[k].kind != "categorical"]
    per_trial = {t.number: trial_rows(spec, cache, t.params) for t in complete}
    out = []
    for key in numeric:
        for movement in movements:
            cells = [c for c, point in enumerate(grid) if point.get("planner.movement") == movement]
            xs = [t.params[key] for t in complete]
            row = [key, movement]
            for d in DIAGNOSTICS:
                ys = [statistics.fmean([r[d] for c in cells for r in per_trial[t.number][c] if r.get(d) is not None]
                                       or [math.nan]) for t in complete]
                ok = [(x, y) for x, y in zip(xs, ys, strict=True) if not math.isnan(y)]
                row.append(spearmanr(*zip(*ok, strict=True)).statistic if len(ok) > 3 else math.nan)
            out.append(row)
    print(table(["parameter", "movement", *DIAGNOSTICS], out))
    report = args.dir / "validation" / "report.md"
    if report.is_file():
        print("## Validation\n\n" + report.read_text().split("\n", 1)[1])


if __name__ == "__main__":
    main()
