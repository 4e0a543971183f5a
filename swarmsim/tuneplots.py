"""``swarmsim plot DIR`` on a tune folder: optimisation history, Pareto front, parameter importances.

- ``history.png``: each objective per trial (complete trials as dots, pruned ones as
  crosses at their last raced value), with the best so far for one objective.
- ``pareto.png`` (two objectives): every complete trial, the Pareto front joined.
- ``importances.png``: Optuna's parameter importances (fANOVA) per objective.
"""

from __future__ import annotations

import json
from pathlib import Path

from swarmsim.analysis import TUNE_STUDY
from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.tuneio import import_optuna, open_storage, read_study, study_name


def _figure(figsize, rows: int = 1, cols: int = 1):
    """A figure on matplotlib's Agg canvas (no display, no pyplot state) and its axes grid."""
    from matplotlib.figure import Figure  # matplotlib only to draw a figure

    fig = Figure(figsize=figsize, layout="constrained")  # every label inside the figure
    return fig, fig.subplots(rows, cols, squeeze=False)


def is_tune_folder(path: Path) -> bool:
    """Whether a results folder is a tune folder (it holds ``study.json``)."""
    return (Path(path) / TUNE_STUDY).is_file()


def _save(fig, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=130, bbox_inches="tight")
    write_atomic(path, buf.getvalue())
    return path


def history_figure(spec, study):
    """Objective values against the trial number."""
    states = import_optuna().trial.TrialState
    n = len(spec.objectives)
    fig, axes = _figure((7, 2.6 * n), n, 1)
    complete = study.get_trials(deepcopy=False, states=(states.COMPLETE,))
    pruned = study.get_trials(deepcopy=False, states=(states.PRUNED,))
    for i, (ax, o) in enumerate(zip(axes[:, 0], spec.objectives, strict=True)):
        ax.plot([t.number for t in complete], [t.values[i] for t in complete], "o", ms=4, label="complete")
        raced = [(t.number, [r for r in t.user_attrs.get("race") or [] if r][-1][i]) for t in pruned
                 if any(t.user_attrs.get("race") or [])]
        if raced:
            ax.plot(*zip(*raced, strict=True), "x", color="tab:red", ms=4, label="pruned (last raced value)")
        if n == 1 and complete:
            best, line = None, []
            for t in sorted(complete, key=lambda t: t.number):
                best = t.values[0] if best is None else (max if o.sign > 0 else min)(best, t.values[0])
                line.append((t.number, best))
            ax.step(*zip(*line, strict=True), where="post", color="k", lw=1, label="best so far")
        ax.set_ylabel(o.name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("trial")
    fig.suptitle(f"{spec.path.stem}: optimisation history", fontsize=10)
    return fig


def pareto_figure(spec, study):
    """The two objectives of every complete trial; the Pareto front joined."""
    states = import_optuna().trial.TrialState
    complete = study.get_trials(deepcopy=False, states=(states.COMPLETE,))
    front = sorted(study.best_trials, key=lambda t: t.values[0])
    fig, axes = _figure((5.5, 4.2))
    ax = axes[0, 0]
    ax.plot([t.values[0] for t in complete], [t.values[1] for t in complete], "o", ms=4, color="tab:grey",
            alpha=0.6, label="trials")
    ax.plot([t.values[0] for t in front], [t.values[1] for t in front], "o-", ms=5, color="tab:blue",
            label="Pareto front")
    for t in front:
        ax.annotate(str(t.number), (t.values[0], t.values[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel(spec.objectives[0].name)
    ax.set_ylabel(spec.objectives[1].name)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{spec.path.stem}: Pareto front", fontsize=10)
    return fig


def importances(spec, study) -> list[dict[str, float]]:
    """Optuna's parameter importances per objective (empty where too few trials)."""
    optuna = import_optuna()
    out = []
    for i in range(len(spec.objectives)):
        try:
            out.append(dict(optuna.importance.get_param_importances(
                study, target=lambda t, i=i: t.values[i],
                evaluator=optuna.importance.FanovaImportanceEvaluator(seed=0))))
        except (ValueError, RuntimeError):
            out.append({})
    return out


def importances_figure(spec, values: list[dict[str, float]]):
    """One horizontal bar chart of importances per objective."""
    n = len(spec.objectives)
    fig, axes = _figure((4.2 * n, 0.3 * len(spec.search) + 1.5), 1, n)
    for ax, o, imp in zip(axes[0], spec.objectives, values, strict=True):
        keys = sorted(spec.search, key=lambda k: imp.get(k, 0.0))
        ax.barh(keys, [imp.get(k, 0.0) for k in keys], color="tab:blue")
        ax.set_xlabel(f"importance for {o.name}")
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(f"{spec.path.stem}: parameter importances (fANOVA)", fontsize=10)
    return fig


def plot_study(out_dir: str | Path, out: str | Path | None = None) -> list[Path]:
    """Draw a tune folder's figures; the paths written.

    Default: ``DIR/history.png``, ``DIR/pareto.png``, ``DIR/importances.png`` (and the
    importances as JSON beside them); with ``out=FILE``: FILE, FILE-pareto, FILE-importances.
    """
    out_dir = Path(out_dir)
    spec, manifest = read_study(out_dir)
    store = open_storage(manifest.get("storage"), out_dir)
    try:
        study = import_optuna().load_study(study_name=manifest.get("study_name") or study_name(spec), storage=store)
    except KeyError:
        raise UsageError(f"{out_dir}: no study in its storage") from None
    if not study.get_trials(deepcopy=False):
        raise UsageError(f"{out_dir}: the study has no trials yet")
    def name(kind: str) -> Path:
        if out is None:
            return out_dir / f"{kind}.png"
        base = Path(out)
        return base if kind == "history" else base.with_name(f"{base.stem}-{kind}{base.suffix or '.png'}")

    written = [_save(history_figure(spec, study), name("history"))]
    if len(spec.objectives) == 2 and study.best_trials:
        written.append(_save(pareto_figure(spec, study), name("pareto")))
    values = importances(spec, study)
    write_atomic(name("importances").with_suffix(".json"), json.dumps(
        {o.name: v for o, v in zip(spec.objectives, values, strict=True)}, indent=2) + "\n")
    if any(values):
        written.append(_save(importances_figure(spec, values), name("importances")))
    return written


__all__ = ["importances", "is_tune_folder", "plot_study"]
