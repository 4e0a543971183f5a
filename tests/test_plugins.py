"""Plug-ins (docs/plugins.md) through the command line: the example package of examples/plugin/
found through its entry point, ``--plugin`` and a scenario's ``plugins`` key, in batches (spawned
workers), sweeps over its own key and ``serve --from``; and the one-line errors of bad plug-ins.

The example is copied into a temporary folder (with a ``.dist-info`` beside it for the entry point)
and put on ``PYTHONPATH`` of the commands, which run as subprocesses: this test process never loads it.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from swarmsim.cli import main

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "plugin"
TINY = {"arena": {"size": 24}, "swarm": {"count": 8}, "run": {"max_steps": 250},
        "decision": {"strategy": "weighted_voter", "explore_steps": 20, "disseminate_steps": 30},
        "planner": {"movement": "homing"}, "weighted_voter": {"exponent": 2.0}}
SERVE_HEADLESS = textwrap.dedent("""
    import sys
    import swarmsim.cli as cli
    from swarmsim import make_simulation

    def headless(spec, **options):  # the viewer's run, without a browser
        sim = make_simulation(spec.scenario, seed=spec.seed.sequence())
        while not sim.done:
            sim.step()
        print(sim.trajectory_hash, spec.row.trajectory_hash)
        print(spec.base_command)
        return 0

    cli.serve = headless
    sys.exit(cli.main(sys.argv[1:]))
""")


def _site(tmp_path: Path, installed: bool) -> Path:
    site = tmp_path / ("installed" if installed else "plain")
    shutil.copytree(EXAMPLE / "swarmsim_example", site / "swarmsim_example")
    if installed:  # what pip would leave: metadata, the entry point, the top-level package
        info = site / "swarmsim_example_plugin-0.1.0.dist-info"
        info.mkdir()
        (info / "METADATA").write_text("Metadata-Version: 2.1\nName: swarmsim-example-plugin\nVersion: 0.1.0\n")
        (info / "entry_points.txt").write_text("[swarmsim.plugins]\nexample = swarmsim_example\n")
        (info / "top_level.txt").write_text("swarmsim_example\n")
    return site


def _cli(site: Path | None, *args: str, script: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, SWARMSIM_PROGRESS="0", PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    if site is not None:
        env["PYTHONPATH"] = str(site)
    command = [sys.executable, "-c", script] if script else [sys.executable, "-m", "swarmsim"]
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=300, env=env, cwd=site)


def _rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _ok(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The example found through its entry point: a batch on two spawned workers, no --plugin."""
    tmp = tmp_path_factory.mktemp("plugins")
    site = _site(tmp, installed=True)
    scenario = tmp / "tiny.yaml"
    scenario.write_text(yaml.safe_dump(TINY))
    _ok(_cli(site, "batch", str(scenario), "--replicates", "2", "--workers", "2", "--seed", "3",
             "--out", str(tmp / "batch")))
    return tmp, site, scenario


def test_an_installed_plugin_runs_in_a_batch_and_is_recorded(installed):
    tmp, _, _ = installed
    rows = _rows(tmp / "batch")
    assert len(rows) == 2 and all(r["error"] == "" and r["trajectory_hash"] for r in rows)
    manifest = json.loads((tmp / "batch" / "manifest.json").read_text())
    assert manifest["plugins"] == [{"module": "swarmsim_example", "distribution": "swarmsim-example-plugin",
                                    "version": "0.1.0"}]
    assert manifest["scenario"]["weighted_voter"] == {"exponent": 2.0}
    assert manifest["scenario"]["homing"] == {"memory": 200}


def test_a_sweep_over_the_plugins_own_key(installed):
    tmp, site, scenario = installed
    sweep = tmp / "exponent.yaml"
    sweep.write_text(yaml.safe_dump({"scenario": str(scenario), "replicates": 1, "seed": 3,
                                     "axes": {"weighted_voter.exponent": [0.0, 6.0]}}))
    _ok(_cli(site, "sweep", str(sweep), "--workers", "1", "--out", str(tmp / "sweep")))
    rows = _rows(tmp / "sweep")
    assert [r["weighted_voter.exponent"] for r in rows] == ["0.0", "6.0"]
    assert all(r["error"] == "" for r in rows)


def test_serve_from_a_row_loads_the_plugin(installed, tmp_path):
    tmp, _, _ = installed
    plain = _site(tmp_path, installed=False)  # --plugin's module, without the entry point: the manifest says
    proc = _ok(_cli(plain, "serve", "--from", str(tmp / "batch"), "--row", "1", script=SERVE_HEADLESS))
    (watched, recorded), command = proc.stdout.splitlines()[0].split(), proc.stdout.splitlines()[1]
    assert watched == recorded == _rows(tmp / "batch")[1]["trajectory_hash"]
    assert "--plugin swarmsim_example" in command


def test_the_three_ways_to_load_are_equivalent(installed, tmp_path):
    """--plugin and the scenario key give the rows the entry point gave; the manifest records no version."""
    tmp, _, scenario = installed
    plain = _site(tmp_path, installed=False)
    keyed = tmp_path / "keyed.yaml"
    keyed.write_text(yaml.safe_dump({**TINY, "plugins": ["swarmsim_example"]}))
    for name, args in (("option", [str(scenario), "--plugin", "swarmsim_example"]), ("key", [str(keyed)])):
        _ok(_cli(plain, "batch", *args, "--replicates", "2", "--workers", "1", "--seed", "3",
                 "--out", str(tmp_path / name)))
        hashes = [r["trajectory_hash"] for r in _rows(tmp_path / name)]
        assert hashes == [r["trajectory_hash"] for r in _rows(tmp / "batch")], name
        manifest = json.loads((tmp_path / name / "manifest.json").read_text())
        assert manifest["plugins"] == [{"module": "swarmsim_example", "distribution": None, "version": None}]


def test_a_resume_with_another_set_of_plugins_is_refused(installed, tmp_path):
    tmp, site, _ = installed
    builtin = tmp_path / "builtin.yaml"
    builtin.write_text(yaml.safe_dump({"arena": {"size": 16}, "swarm": {"count": 4}, "run": {"max_steps": 20}}))
    out = tmp_path / "b"
    _ok(_cli(site, "batch", str(builtin), "--replicates", "1", "--workers", "1", "--out", str(out)))
    proc = _cli(None, "batch", str(builtin), "--replicates", "1", "--workers", "1", "--out", str(out))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "made with plug-ins swarmsim_example, this one has none" in proc.stderr


def test_the_plugins_section_is_validated_as_a_builtin_one(installed):
    _, site, scenario = installed
    for setting, reason in (("weighted_voter.exponnt=1", "weighted_voter.exponnt: unknown key (did you mean "
                                                         "'weighted_voter.exponent'?)"),
                            ("weighted_voter.exponent=lots", "weighted_voter.exponent: expected a number, got 'lots'"),
                            ("homing.memory=0", "homing.memory: must be greater than or equal to 1, got 0"),
                            ("weighted_votr.exponent=1", "weighted_votr: unknown key (did you mean 'weighted_voter'?)")):
        proc = _cli(site, "run", str(scenario), "--set", setting)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and reason in proc.stderr, proc.stderr


# -- bad plug-ins: in this process, with the registries restored afterwards ------------------------------


@pytest.fixture
def clean_registries(monkeypatch, tmp_path):
    """Put ``tmp_path`` on sys.path and undo every registration and loaded module afterwards."""
    from swarmsim import config, plugins

    registries = [kind[0] for kind in plugins.KINDS.values()] + [config.SECTIONS]
    saved = [dict(r) for r in registries]
    monkeypatch.setattr(plugins, "_loaded", [])
    monkeypatch.setattr(plugins, "_origins", dict(plugins._origins))
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    yield tmp_path
    for registry, old in zip(registries, saved, strict=True):
        registry.clear()
        registry.update(old)
    for name in set(sys.modules) - before:
        del sys.modules[name]


BAD_PLUGINS = {
    "no_choice": ("from swarmsim.planners import Planner\nfrom swarmsim.plugins import register_planner\n"
                  "@register_planner\nclass Lazy(Planner):\n    name = 'lazy'\n",
                  "plug-in no_choice: planner 'lazy' (Lazy) does not implement the planner interface: missing choose or plan"),
    "no_delivery": ("from swarmsim.plugins import register_loss_model\nclass Loss:\n    name = 'lossy'\n"
                    "register_loss_model(Loss)\n",
                    "plug-in no_delivery: loss_model 'lossy' (Loss) does not implement the loss_model interface: "
                    "missing label, delivery"),
    "takes_dc": ("from swarmsim.strategies import Strategy\nfrom swarmsim.plugins import register_strategy\n"
                 "@register_strategy\nclass Mine(Strategy):\n    name = 'dc'\n",
                 "plug-in takes_dc: strategy 'dc' (decision.strategy) is already registered by swarmsim (built in)"),
    "broken": ("import no_such_module_anywhere\n",
               "plug-in broken: cannot import it (ModuleNotFoundError: No module named 'no_such_module_anywhere')"),
    "raises": ("raise RuntimeError('boom')\n", "plug-in raises: importing it failed (RuntimeError: boom)"),
}


@pytest.mark.parametrize("module", sorted(BAD_PLUGINS))
def test_a_bad_plugin_is_one_line_naming_it_and_exit_2(module, clean_registries, capsys):
    source, message = BAD_PLUGINS[module]
    (clean_registries / f"{module}.py").write_text(source)
    assert main(["run", str(REPO / "scenarios" / "continuous.yaml"), "--plugin", module]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {message}\n"


def test_two_plugins_with_one_name_are_named_both(clean_registries, capsys):
    body = ("from swarmsim.strategies import Strategy\nfrom swarmsim.plugins import register_strategy\n"
            "@register_strategy\nclass Twin(Strategy):\n    name = 'twin'\n")
    for module in ("first", "second"):
        (clean_registries / f"{module}.py").write_text(body)
    keyed = clean_registries / "twins.yaml"
    keyed.write_text(yaml.safe_dump({"plugins": ["first", "second"], "decision": {"strategy": "twin"}}))
    assert main(["check", str(keyed)]) == 2
    assert capsys.readouterr().err == (f"error: {keyed}: plugins: plug-in second: strategy 'twin' "
                                       "(decision.strategy) is already registered by plug-in first\n")
    from swarmsim.strategies import STRATEGIES

    assert "twin" in STRATEGIES  # the first one's stays; the second registered nothing


def test_a_batch_from_a_script_without_the_main_guard_says_so(tmp_path):
    script = tmp_path / "study.py"
    script.write_text(textwrap.dedent(f"""
        from swarmsim.batch import run_batch
        run_batch({str(REPO / "scenarios" / "continuous.yaml")!r}, ["run.max_steps=10"], 2, 2, out_dir={str(tmp_path / "out")!r})
    """))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert f"{script}, line 3, starts a batch of worker processes outside `if __name__ == \"__main__\":`" in last
    assert "keep dying" not in proc.stderr and not (tmp_path / "out").exists()
    guarded = tmp_path / "guarded.py"
    guarded.write_text("from swarmsim.executors import unguarded_main\n"
                       "if __name__ == '__main__':\n    print(unguarded_main())\n")
    assert subprocess.run([sys.executable, str(guarded)], capture_output=True, text=True,
                          timeout=60).stdout == "None\n"
