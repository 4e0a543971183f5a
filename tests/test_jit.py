"""The compiled engine's set-up (swarmsim/jit.py): cache location, the compile notice, failures.

The subprocess tests compile every kernel from scratch into a temporary cache (about a
minute of one core each on CI), two at a time; nothing here asserts a timing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from swarmsim import jit
from swarmsim.errors import EngineUnavailable

REPO = Path(__file__).resolve().parents[1]
RUN = [sys.executable, "-m", "swarmsim", "run", str(REPO / "scenarios" / "continuous.yaml"),
       "--set", "run.max_steps=3", "--no-progress"]


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in (jit.CACHE_ENV, "XDG_CACHE_HOME")}
    env.update(extra)
    return env


def _cache_files(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.suffix in (".nbi", ".nbc")]


def test_cache_dir_is_per_user(monkeypatch, tmp_path):
    monkeypatch.delenv(jit.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.cache_dir() == tmp_path / "xdg" / "swarmsim" / "numba"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert jit.cache_dir() == Path.home() / ".cache" / "swarmsim" / "numba"
    monkeypatch.setenv(jit.CACHE_ENV, str(tmp_path / "mine"))
    assert jit.cache_dir() == tmp_path / "mine"


def test_an_edited_kernel_helper_gets_a_cache_folder_of_its_own(tmp_path):
    """numba keys a cached kernel on its own file: a change to a helper in another file must
    still miss the cache, so the cache folder is named by every kernel source."""
    kernels = Path(jit.__file__).parent / "kernels"
    copy = tmp_path / "kernels"
    copy.mkdir()
    for path in kernels.glob("*.py"):
        (copy / path.name).write_bytes(path.read_bytes())
    assert jit.sources_digest(copy) == jit.sources_digest()
    (copy / "factor.py").write_text((copy / "factor.py").read_text() + "\n# edited\n")
    assert jit.sources_digest(copy) != jit.sources_digest()
    assert Path(jit._cache() or jit.cache_dir() / jit.sources_digest()).name == jit.sources_digest()


def test_the_versions_line_names_platform_and_packages():
    line = jit.versions()
    for word in ("platform", "Python", "numba", "llvmlite", "numpy"):
        assert word in line
    message = str(jit.unavailable("something\nbroke"))
    assert "\n" not in message and "something broke" in message and "platform" in message


@pytest.fixture(scope="module")
def fresh_compiles(tmp_path_factory):
    """Two runs that compile every kernel from scratch, started side by side (each is about a
    minute of one core on CI): ``first`` into a fresh cache, ``unwritable`` with a cache path
    below a file. Each test reads its own (``communicate()``)."""
    root = tmp_path_factory.mktemp("compiles")
    blocker = root / "a-file"
    blocker.write_text("not a directory\n")  # no directory can be made below a file, even as root
    caches = {"first": root / "cache", "unwritable": blocker / "cache"}
    procs = {name: subprocess.Popen(RUN, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=root,
                                    env=_env(**{jit.CACHE_ENV: str(cache)}))
             for name, cache in caches.items()}
    yield {name: (proc, caches[name], root) for name, proc in procs.items()}
    for proc in procs.values():
        proc.kill()
        proc.wait()


def _finished(proc: subprocess.Popen) -> subprocess.CompletedProcess:
    out, err = proc.communicate(timeout=300)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.slow
def test_first_run_compiles_once_into_the_user_cache_then_loads_it(fresh_compiles):
    proc, cache, cwd = fresh_compiles["first"]
    first = _finished(proc)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(jit.COMPILING_MESSAGE) == 1
    assert _cache_files(cache), "nothing was cached"
    second = subprocess.run(RUN, capture_output=True, text=True, env=_env(**{jit.CACHE_ENV: str(cache)}),
                            cwd=cwd, timeout=300)
    assert second.returncode == 0, second.stderr
    assert jit.COMPILING_MESSAGE not in second.stderr
    assert second.stdout.split("hash")[-1] == first.stdout.split("hash")[-1]  # the same run
    # Never beside the sources (the repository or site-packages).
    assert not _cache_files(REPO / "swarmsim")


def _cpu_targets() -> list[str]:
    """LLVM CPU names this machine can run, from the x86-64 baseline (SSE2) up: AVX2, AVX-512."""
    try:
        flags = set(Path("/proc/cpuinfo").read_text().split())
    except OSError:
        flags = set()
    return ["x86-64", *(["haswell"] if {"avx2", "fma"} <= flags else []),
            *(["skylake-avx512"] if "avx512f" in flags else [])]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux") or os.uname().machine != "x86_64", reason="x86-64 Linux")
def test_the_same_seed_gives_the_same_run_whatever_cpu_the_kernels_are_compiled_for(tmp_path):
    # Each target compiles every kernel afresh into its own cache (NUMBA_CPU_NAME): vector widths
    # and fused multiply-adds differ, and the GP's sums may round differently; the runs may not.
    run = [*RUN[:-3], "--set", "run.max_steps=400", "--set", "run.stop_at_consensus=false", "--json", "--no-progress"]
    procs = {cpu: subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                                   env=_env(NUMBA_CPU_NAME=cpu, **{jit.CACHE_ENV: str(tmp_path / cpu)}))
             for cpu in _cpu_targets()}  # side by side: each compiles every kernel, the test's long part
    rows = {}
    try:
        for cpu, proc in procs.items():
            out, err = proc.communicate(timeout=900)
            assert proc.returncode == 0, err
            rows[cpu] = json.loads(out)
    finally:
        for proc in procs.values():
            proc.kill()
            proc.wait()
    base = rows["x86-64"]
    for cpu, row in rows.items():
        assert row["trajectory_hash"] == base["trajectory_hash"], cpu
        assert row["map_error"] == pytest.approx(base["map_error"], rel=0, abs=1e-12), cpu


@pytest.mark.slow
def test_an_unwritable_cache_still_runs_compiling_in_memory(fresh_compiles):
    done = _finished(fresh_compiles["unwritable"][0])
    assert done.returncode == 0, done.stderr
    assert jit.COMPILING_MESSAGE in done.stderr and "not writable" in done.stderr
    assert not _cache_files(REPO / "swarmsim")


def test_without_numba_the_command_line_says_so_in_one_line(tmp_path):
    fake = tmp_path / "fake" / "numba"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text('raise ImportError("numba is not installed (simulated)")\n')
    env = _env(PYTHONPATH=os.pathsep.join([str(fake.parent), str(REPO)]))
    proc = subprocess.run(RUN, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "compiled engine is unavailable" in lines[0] and "numba cannot be imported" in lines[0]
    assert "platform" in lines[0] and "Python" in lines[0] and "numpy" in lines[0]


@pytest.mark.slow
def test_a_kernel_that_does_not_compile_is_reported_in_one_line(tmp_path):
    script = textwrap.dedent("""
        import sys
        from swarmsim import jit
        from swarmsim.cli import main

        @jit.kernel("i8(i8)")
        def broken(x):
            return x + "text"  # no such operation: numba refuses to type it

        sys.exit(main(sys.argv[1:]))
    """)
    path = tmp_path / "broken.py"
    path.write_text(script)
    # the suite's own cache: the real kernels load from it, and only the broken one compiles (and
    # fails, writing nothing); a fresh cache would compile every kernel first, a minute on CI
    proc = subprocess.run([sys.executable, str(path), *RUN[3:]], capture_output=True, text=True,
                          env=_env(**{jit.CACHE_ENV: str(jit.cache_dir())}), cwd=tmp_path, timeout=300)
    assert proc.returncode == 1
    lines = [line for line in proc.stderr.strip().splitlines() if jit.COMPILING_MESSAGE not in line]
    assert len(lines) == 1, proc.stderr
    assert "broken" in lines[0] and "failed to compile" in lines[0] and "platform" in lines[0]


def test_load_raises_engine_unavailable_for_a_kernel_that_does_not_compile(monkeypatch):
    # every real kernel first: the state put back after this test must say they are compiled
    # (they are, and disabled), or the next load() would try to compile them again
    jit.load()
    monkeypatch.setattr(jit, "_KERNELS", list(jit._KERNELS))
    monkeypatch.setattr(jit, "_state", dict(jit._state))

    @jit.kernel("i8(i8)")
    def broken(x):
        return x + "text"

    with pytest.raises(EngineUnavailable, match="broken.*failed to compile"):
        jit.load()


def test_kernels_refuse_other_argument_types():
    import numpy as np

    from swarmsim.kernels import world

    jit.load()
    with pytest.raises(TypeError):
        world.cells_of(np.zeros((3, 2), dtype=np.float32), 8)  # no silent recompilation
