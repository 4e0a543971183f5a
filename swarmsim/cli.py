"""The ``swarmsim`` command line: run, batch, sweep, tune, plot, serve, record, check, scenarios.

Exit status: 0 success, 2 bad input (one line on stderr, no traceback), 1 anything else
(the compiled engine unavailable on this machine: one line too).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from swarmsim.batch import run_batch
from swarmsim.check import check_determinism
from swarmsim.errors import EngineUnavailable, ScenarioError, UsageError
from swarmsim.files import write_trace_csv
from swarmsim.mapfile import check_map_files
from swarmsim.plots import plot_results
from swarmsim.plugins import load as load_plugins
from swarmsim.plugins import load_installed
from swarmsim.process import one_blas_thread, package_version
from swarmsim.record import Options, describe, record
from swarmsim.rng import replicate_seed
from swarmsim.row import jsonable, run_once
from swarmsim.scenario import defaults_note, load_scenario
from swarmsim.shipped import shipped_listing
from swarmsim.sweep import run_sweep
from swarmsim.trends import plot_trend
from swarmsim.tune import run_tune
from swarmsim.tuneplots import is_tune_folder, plot_study
from swarmsim.tunevalidate import run_validation
from swarmsim.viewer.frame import LAYERS
from swarmsim.viewer.runspec import from_arguments, print_warnings
from swarmsim.viewer.server import serve

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2
SCENARIO_HELP = "scenario YAML file, or a shipped scenario's name such as continuous (swarmsim scenarios)"


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message}")


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def _pos_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _port(text: str) -> int:
    value = _nonneg_int(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 1..65535, got {value}")
    return value


def add_plugin_option(p: argparse.ArgumentParser) -> None:
    """``--plugin MODULE`` (repeatable): the one definition every command that reads a scenario shares;
    :func:`main` loads the modules before the command runs."""
    p.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="MODULE",
                   help="import a plug-in module that registers strategies, planners, ... (repeatable; "
                        "installed plug-ins and a scenario's 'plugins' key load without it)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmsim", description="Collective decision making in communication-constrained environments.")
    parser.add_argument("--version", action="version", version=f"swarmsim {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_args(p, seed_help="seed of the run (default: run.seed of the scenario)"):
        p.add_argument("scenario", help=SCENARIO_HELP)
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a dotted scenario key, e.g. decision.strategy=dmmd (repeatable)")
        p.add_argument("--seed", type=_nonneg_int, default=None, help=seed_help)
        add_plugin_option(p)

    def trace_every_arg(p):
        p.add_argument("--trace-every", type=_pos_int, default=0, metavar="N",
                       help="also record every N-th step's trace of each replicate in DIR/traces/ "
                            "(swarmsim.load_traces reads them); a resume must give the same N")

    p = sub.add_parser("run", help="one headless run")
    scenario_args(p)
    p.add_argument("--replicate", type=_nonneg_int, default=None,
                   help="reproduce replicate I of a batch seeded with --seed (SeedSequence(seed).spawn(n)[I])")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.add_argument("--trace", type=Path, default=None, metavar="FILE", help="write the per-timestep series as CSV (and a dynamic run's map history "
                        "beside it as FILE-stem.maps.npz)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")

    p = sub.add_parser("batch", help="seeded replicates in parallel, resumable")
    scenario_args(p, "root seed: replicate i is seeded from SeedSequence(ROOT).spawn(N)[i] (default: run.seed)")
    p.add_argument("--replicates", type=_pos_int, required=True)
    p.add_argument("--workers", type=_pos_int, default=None, help="worker processes (default: one per core)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (default: on a terminal; SWARMSIM_PROGRESS=always forces it)")
    p.add_argument("--retry-errors", action="store_true", help="on resume, run failed (error) replicates again")
    trace_every_arg(p)

    p = sub.add_parser("sweep", help="a grid of overrides times replicates (the paper's figures)")
    p.add_argument("sweep_file", type=Path, help="sweep YAML file, or a shipped sweep's name (swarmsim scenarios)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="fix a dotted scenario key on top of the file's 'set' for every cell, e.g. "
                        "radio.empty_observation=skip (repeatable; not an axis or variant of the file)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--workers", type=_pos_int, default=None)
    add_plugin_option(p)
    p.add_argument("--replicates", type=_pos_int, default=None, help="override the sweep file's replicates")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (default: on a terminal; SWARMSIM_PROGRESS=always forces it)")
    p.add_argument("--retry-errors", action="store_true", help="on resume, run failed (error) replicates again")
    trace_every_arg(p)

    p = sub.add_parser("tune", help="a parameter search over a study file (Optuna), resumable",
                       description="Search the keys of a study file's 'search' for its objectives "
                                   "(docs/tuning.md): swarmsim tune STUDY.yaml --out DIR, then "
                                   "swarmsim tune --validate DIR on held-out seeds.")
    p.add_argument("study_file", type=Path, nargs="?", default=None,
                   help="study YAML file, or a shipped study's name (swarmsim scenarios)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="the study's folder (study.db, trials.csv, ...)")
    p.add_argument("--trials", type=_pos_int, default=None, help="the total number of trials (default: the file's)")
    p.add_argument("--workers", type=_pos_int, default=None, help="worker processes (default: one per core)")
    p.add_argument("--storage", default=None, metavar="URL",
                   help="an Optuna storage URL shared by several machines (default: sqlite:///DIR/study.db)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="fix a dotted scenario key for every trial and cell (repeatable)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (default: on a terminal; SWARMSIM_PROGRESS=always forces it)")
    p.add_argument("--validate", type=Path, default=None, metavar="DIR",
                   help="instead: rerun the best trial (or each Pareto point) and the defaults on held-out seeds")
    p.add_argument("--replicates", type=_pos_int, default=20, help="with --validate: replicates per cell (default 20)")
    p.add_argument("--trial", dest="trial_numbers", type=_nonneg_int, action="append", default=None, metavar="N",
                   help="with --validate: validate trial N instead of the best (repeatable)")
    add_plugin_option(p)

    p = sub.add_parser("plot", help="paper-style figures from batch or sweep results")
    p.add_argument("results", type=Path, metavar="DIR")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="figure file (.png/.pdf/.svg); the estimates figure goes beside it as FILE-estimates "
                        "(default: DIR/consensus.png and DIR/estimates.png)")
    add_plugin_option(p)  # a plug-in layout's or planner's label and colour
    p.add_argument("--title", default=None, help="title of the figures (default: the sweep's description)")
    p.add_argument("--against", default=None, metavar="KEY",
                   help="instead: one figure against a numeric swept key (e.g. comms.patch_size): time to "
                        "consensus, outcomes and mechanism diagnostics per strategy and movement")

    def run_args(p, verb):  # a scenario and seed, or a row of a results folder (serve, record)
        p.add_argument("scenario", nargs="?", default=None, help=SCENARIO_HELP + " (or use --from)")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a dotted scenario key, e.g. decision.strategy=dmmd (repeatable)")
        p.add_argument("--seed", type=_nonneg_int, default=None, help="seed of the run (default: run.seed of the scenario)")
        p.add_argument("--replicate", type=_nonneg_int, default=None, metavar="I",
                       help=f"{verb} replicate I of a batch seeded with --seed, as swarmsim run --replicate")
        p.add_argument("--from", dest="from_dir", type=Path, default=None, metavar="DIR",
                       help=f"a batch or sweep results folder (results.csv and manifest.json): {verb} one of its rows")
        p.add_argument("--row", type=_nonneg_int, default=None, metavar="K",
                       help="with --from: the K-th data row of DIR/results.csv, counted from 0 (as the replicate and "
                            "cell columns); the run is that replicate's scenario and seed, so it ends with the "
                            "row's trajectory_hash")
        add_plugin_option(p)

    p = sub.add_parser("serve", help="the live viewer in the browser",
                       description="Serve the live viewer of one run; the run starts when the first browser "
                                   "connects. Either a SCENARIO (with --set, --seed, --replicate) or "
                                   "--from DIR --row K.")
    run_args(p, "watch")
    p.add_argument("--loop", action="store_true",
                   help="when a run finishes, show its outcome for a few seconds, then run the next seed (demos)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1, this machine only; any other prints a warning)")
    p.add_argument("--port", type=_port, default=8080, help="port to bind (default 8080; a busy port is an error)")
    p.add_argument("--share", action="store_true", help="show viser's share button (off by default)")

    p = sub.add_parser("record", help="a headless video of one run's arena (MP4 or GIF)",
                       description="A video of one run (that of swarmsim run: the same trajectory hash) "
                                   "from a SCENARIO (--set, --seed, --replicate) or --from DIR --row K.")
    run_args(p, "record")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="the video: FILE.mp4 (H.264) or FILE.gif")
    p.add_argument("--layer", choices=list(LAYERS), default="quality", help="the arena's layer (default: the "
                   "true communication quality q_c); the GP layers show --gp-robot's map (or robot 0's)")
    p.add_argument("--gp-robot", type=_nonneg_int, default=None, metavar="I",
                   help="ring robot I and show its GP mean map beside the arena")
    p.add_argument("--every", type=_pos_int, default=10, metavar="N", help="timesteps per frame (default 10)")
    p.add_argument("--fps", type=_pos_int, default=15, help="frames per second of the video (default 15)")
    p.add_argument("--size", type=_pos_int, default=512, metavar="PX",
                   help="the arena's side in pixels, a multiple of 16 (default 512)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")

    p = sub.add_parser("check", help="determinism checker: same scenario + seed = identical run")
    scenario_args(p)
    p.add_argument("--steps", type=_pos_int, default=300, help="timesteps to compare (default 300)")
    p.add_argument("--gp-oracle", action="store_true",
                   help="also compare a run with gp.backend=sklearn (slow; the reference GP)")

    sub.add_parser("scenarios", help="the shipped scenarios and sweeps, by name, one line each")
    return parser


def _load(args):
    return load_scenario(args.scenario, args.overrides)


def _note_defaults(args, scenario) -> None:
    """On stderr, once the input is accepted: an empty scenario file runs the model's defaults."""
    note = defaults_note(args.scenario, scenario)
    if note:
        print(note, file=sys.stderr)


def cmd_run(args) -> int:
    scenario = _load(args)
    seed = scenario.run.seed if args.seed is None else args.seed
    run_seed = replicate_seed(seed, args.replicate) if args.replicate is not None else seed
    if args.trace is not None and args.trace.parent and not args.trace.parent.exists():
        raise UsageError(f"--trace {args.trace}: folder {args.trace.parent} does not exist")
    if args.trace is not None and args.trace.is_dir():
        raise UsageError(f"--trace {args.trace}: is a directory, expected a CSV file name")
    check_map_files(scenario)
    _note_defaults(args, scenario)
    bar, on_step = _step_progress(scenario.run.max_steps, args.no_progress)
    try:
        row, trace = run_once(scenario, run_seed, replicate=args.replicate, record_trace=args.trace is not None, on_step=on_step)
    finally:
        if bar is not None:
            bar.close()
    row["seed"] = seed
    if args.trace is not None:
        write_trace_csv(args.trace, trace)
    if args.json:
        print(json.dumps({k: jsonable(v) for k, v in row.items()}))
    else:
        when = f"at step {row['consensus_step']}" if row["consensus_step"] is not None else f"after {row['steps_run']} steps"
        print(f"{row['outcome']}: consensus belief {row['consensus_belief']} {when}; "
              f"estimate error {row['estimate_error']:.3f}; {row['wall_s']:.2f} s; hash {row['trajectory_hash'][:16]}")
    return EXIT_OK


def _step_progress(max_steps: int, no_progress: bool):
    """The bar of a run's steps and the ``on_step(t)`` that moves it, on a terminal; else (None, None)."""
    if not sys.stderr.isatty() or no_progress:
        return None, None
    bar = progress_bar(max_steps, sys.stderr)
    last = [0]

    def on_step(t):
        if t - last[0] >= 100:
            bar.update(t - last[0])
            last[0] = t

    return bar, on_step


def progress_bar(max_steps: int, stream):
    """``swarmsim run``'s progress bar: steps done, elapsed time and steps/s.

    No percentage and no ETA: a run usually stops at consensus long before
    ``run.max_steps``, so both would be false.
    """
    from tqdm import tqdm  # only with a bar to show: a run on a terminal

    return tqdm(total=max_steps, file=stream, leave=False, unit=" steps",
                bar_format="{n_fmt} steps (at most {total_fmt}) [{elapsed}, {rate_fmt}]")


def cmd_batch(args) -> int:
    return run_batch(
        scenario_path=args.scenario, overrides=args.overrides, replicates=args.replicates,
        workers=args.workers, root_seed=args.seed, out_dir=args.out, backend=args.backend,
        ray_address=args.ray_address, progress=not args.no_progress, retry_errors=args.retry_errors,
        trace_every=args.trace_every,
    )


def cmd_sweep(args) -> int:
    return run_sweep(
        sweep_file=args.sweep_file, out_dir=args.out, workers=args.workers, replicates=args.replicates,
        backend=args.backend, ray_address=args.ray_address, progress=not args.no_progress,
        retry_errors=args.retry_errors, overrides=args.overrides, trace_every=args.trace_every,
    )


def cmd_tune(args) -> int:
    if args.validate is not None:
        given = [n for n, v in (("STUDY", args.study_file), ("--out", args.out), ("--set", args.overrides or None),
                                ("--trials", args.trials)) if v is not None]
        if given:
            raise UsageError(f"--validate DIR reads the study from DIR; drop {', '.join(given)}")
        return run_validation(args.validate, args.replicates, args.trial_numbers, args.workers, args.storage,
                              progress=not args.no_progress)
    if args.study_file is None or args.out is None:
        raise UsageError("swarmsim tune: give STUDY.yaml --out DIR (or --validate DIR)")
    if args.trial_numbers:
        raise UsageError("--trial needs --validate DIR")
    return run_tune(args.study_file, args.out, args.trials, args.workers, args.storage, args.overrides,
                    args.backend, args.ray_address, progress=not args.no_progress)


def cmd_plot(args) -> int:
    if args.against is not None:
        print(plot_trend(args.results, args.against, args.out, args.title))
        return EXIT_OK
    if is_tune_folder(args.results):
        for path in plot_study(args.results, args.out):
            print(path)
        return EXIT_OK
    written = plot_results(args.results, args.out, args.title)
    for path in written:
        print(path)
    return EXIT_OK


def _run_spec(args, command: str):
    return from_arguments(command, args.scenario, args.overrides, args.seed, args.replicate, args.from_dir, args.row)


def cmd_serve(args) -> int:
    spec = _run_spec(args, "serve")
    return serve(spec, host=args.host, port=args.port, share=args.share, loop=args.loop, exit_process=True)


def cmd_record(args) -> int:
    spec = _run_spec(args, "record")
    print_warnings(spec)
    options = Options(layer=args.layer, every=args.every, fps=args.fps, size=args.size, gp_robot=args.gp_robot)
    bar, on_step = _step_progress(spec.scenario.run.max_steps, args.no_progress)
    try:
        recording = record(spec, args.out, options, on_step=on_step)
    finally:
        if bar is not None:
            bar.close()
    print(describe(recording))
    return EXIT_OK


def cmd_check(args) -> int:
    scenario = _load(args)
    seed = scenario.run.seed if args.seed is None else args.seed
    report = check_determinism(args.scenario, args.overrides, seed, args.steps, gp_oracle=args.gp_oracle)
    _note_defaults(args, scenario)
    print(report.message)
    return EXIT_OK if report.ok else EXIT_FAIL


def cmd_scenarios(args) -> int:
    print(shipped_listing())
    return EXIT_OK


COMMANDS = {"run": cmd_run, "batch": cmd_batch, "sweep": cmd_sweep, "tune": cmd_tune, "plot": cmd_plot, "serve": cmd_serve, "record": cmd_record, "check": cmd_check,
            "scenarios": cmd_scenarios}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``swarmsim`` console script."""
    try:
        args = build_parser().parse_args(argv)
        load_installed()  # installed plug-ins first, then --plugin: a clash names the --plugin module
        load_plugins(getattr(args, "plugins", []))
        with one_blas_thread():  # every command, as its workers (swarmsim/process.py)
            return COMMANDS[args.command](args)
    except (ScenarioError, UsageError) as exc:
        print(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except EngineUnavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
