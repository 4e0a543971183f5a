"""The release (docs/release.md): ``python -m build`` makes an sdist and, from it, a wheel that holds
what a user needs and nothing of development, and the wheel installed into a fresh virtual
environment outside the clone works from an empty folder.

The fresh environment gets the wheel alone (``pip install --no-deps``, before anything else is
visible to it); its dependencies come from this environment's site-packages through a ``.pth``
file written after the install, so the test downloads nothing but the build's own backend and
still runs the installed package, not the clone: it checks where ``swarmsim`` is imported from.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10: pytest's own TOML reader
    import tomli as tomllib

from swarmsim import load_scenario, make_simulation

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
#: What a clone holds that is not the project's (environments, caches, outputs): not copied to build from.
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", ".*_cache",
                                     ".hypothesis", "results", "out")
RUN = ["--set", "run.max_steps=150", "--seed", "5"]


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    """``python -m build`` (the sdist, then the wheel from it) on a copy of the clone."""
    tmp = tmp_path_factory.mktemp("release")
    shutil.copytree(ROOT, tmp / "src", ignore=NOT_SOURCES)
    proc = subprocess.run([sys.executable, "-m", "build", "--outdir", str(tmp / "dist"), str(tmp / "src")],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return tmp / "dist"


def _expected_package_files() -> set[str]:
    """The wheel's files under swarmsim/: every module, the viewer's, the shipped scenarios and maps."""
    files = {f"swarmsim/{p.relative_to(ROOT / 'swarmsim').as_posix()}" for p in (ROOT / "swarmsim").rglob("*.py")}
    files |= {f"swarmsim/viewer/{p.relative_to(ROOT / 'viewer').as_posix()}" for p in (ROOT / "viewer").rglob("*.py")}
    files |= {f"swarmsim/scenarios/{p.relative_to(ROOT / 'scenarios').as_posix()}"
              for p in (ROOT / "scenarios").rglob("*") if p.is_file() and p.suffix in (".py", ".yaml", ".png")}
    return files


def test_the_wheel_holds_what_a_user_needs_and_nothing_of_development(dist):
    [wheel] = dist.glob("*.whl")
    assert wheel.name == f"swarmsim-{VERSION}-py3-none-any.whl"
    names = zipfile.ZipFile(wheel).namelist()
    info = f"swarmsim-{VERSION}.dist-info"
    assert {n.split("/")[0] for n in names} == {"swarmsim", info}
    assert {n for n in names if n.startswith("swarmsim/")} == _expected_package_files()
    assert "swarmsim/scenarios/dynamic/maps/east.png" in names and "swarmsim/kernels/gp.py" in names
    assert f"{info}/licenses/LICENSE" in names
    assert not [n for n in names if n.endswith((".csv", ".pyc", ".md")) or "tests/" in n or "docs/" in n]
    metadata = zipfile.ZipFile(wheel).read(f"{info}/METADATA").decode()
    assert f"\nVersion: {VERSION}\n" in metadata and "\nLicense-Expression: MIT\n" in metadata
    assert "swarmsim = swarmsim.cli:main" in zipfile.ZipFile(wheel).read(f"{info}/entry_points.txt").decode()


def test_the_sdist_holds_the_sources_licence_citation_and_changelog(dist):
    import tarfile

    [sdist] = dist.glob("*.tar.gz")
    top = f"swarmsim-{VERSION}"
    with tarfile.open(sdist) as tar:
        names = {n.removeprefix(top + "/") for n in tar.getnames()}
    assert {"LICENSE", "CITATION.cff", "CHANGELOG.md", "README.md", "pyproject.toml", "MANIFEST.in",
            "scenarios/continuous.yaml", "scenarios/__init__.py", "viewer/server.py", "swarmsim/cli.py"} <= names
    assert not [n for n in names if n.startswith(("tests/", "docs/", "benchmarks/", "scripts/", ".ci/"))]


def _fresh_environment(wheel: Path, root: Path) -> Path:
    """A virtual environment under ``root`` with the wheel installed, then this environment's
    site-packages appended to its path (after its own) for the dependencies."""
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    proc = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                           "--no-index", "-q", str(wheel)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                         capture_output=True, text=True, check=True).stdout.strip()
    outer = [*site.getsitepackages(), *([site.getusersitepackages()] if site.ENABLE_USER_SITE else [])]
    (Path(own) / "zz_dependencies.pth").write_text("".join(f"{p}\n" for p in outer if Path(p).is_dir()))
    return venv


def test_the_installed_wheel_works_from_an_empty_folder_without_the_clone(dist, tmp_path):
    [wheel] = dist.glob("*.whl")
    venv = _fresh_environment(wheel, tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv), PYTHONHASHSEED="0",
               SWARMSIM_CACHE_DIR=str(tmp_path / "cache"))

    def run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
        proc = subprocess.run(list(args), cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
        assert proc.returncode == 0, f"{args}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
        return proc

    where = json.loads(run(str(venv / "bin" / "python"), "-c", (
        "import json, swarmsim, swarmsim.viewer, swarmsim.scenarios; from swarmsim.sweep import load_sweep; "
        "from swarmsim.study import load_study; caco = load_study('tune/caco'); "
        "fig2 = load_sweep('paper/fig2'); schedule = swarmsim.load_scenario('dynamic/schedule'); "
        "print(json.dumps([swarmsim.__file__, swarmsim.viewer.__file__, swarmsim.scenarios.__file__, "
        "str(fig2.scenario), str(caco.scenario), [m for _, m in schedule.dynamics.schedule], swarmsim.__version__]))")).stdout)
    *files, maps, version = where
    assert all(Path(f).is_relative_to(venv) for f in [*files, *maps]), where
    assert version == VERSION and all(Path(m).is_file() for m in maps)

    assert run("swarmsim", "--version").stdout.strip() == f"swarmsim {VERSION}"
    row = json.loads(run("swarmsim", "run", "continuous", "--json", *RUN).stdout)
    clone = make_simulation(load_scenario(ROOT / "scenarios" / "continuous.yaml", RUN[1:2]), seed=5)
    clone.run()
    assert row["steps_run"] == clone.t and row["trajectory_hash"] == clone.trajectory_hash

    run("swarmsim", "batch", "distributed", "--replicates", "2", "--workers", "2", "--out", "batch",
        "--set", "run.max_steps=100", "--no-progress")
    with open(work / "batch" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["replicate"] for r in rows) == ["0", "1"] and all(r["outcome"] != "error" for r in rows)
    assert json.loads((work / "batch" / "manifest.json").read_text())["version"] == VERSION

    assert "--from DIR" in run("swarmsim", "serve", "--help").stdout
    assert "paper/fig2" in run("swarmsim", "scenarios").stdout
    assert sorted(p.name for p in work.iterdir()) == ["batch"]  # nothing written beside it
