"""Rules over the source: safe YAML only, no global random generators, a pure core.

- ``lint-imports`` (the contracts in pyproject.toml's ``[tool.importlinter]``): the core
  (the scenario model, its registries, world, dynamics, physics, radio, decision,
  strategies, commsmap, planners, simulation, outcomes, diagnostics and the compiled
  kernels) imports nothing of YAML, the viewer, plotting, progress bars, Ray, images
  or the I/O layers, not even through another module, and no file, process or
  command-line module of the standard library itself;
- ruff's S506 and TID251 (banned: every non-safe YAML loader, the ``random`` module) and
  NPY002 (the global ``numpy.random`` state), configured in pyproject.toml;
- here, with :mod:`ast` (so comments and docstrings never count): the core does no file
  or console I/O (``swarmsim/jit.py``, the compiler's configuration with its cache
  directory and its notice on stderr, is not core).
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE_NAMES = ("config", "registry", "layouts", "loss_models", "world", "dynamics", "physics", "radio", "decision",
              "strategies", "commsmap", "forgetting", "sklearn_covariance", "planners", "simulation", "outcomes", "diagnostics", "kernels")
CORE = sorted(
    p for name in CORE_NAMES
    for p in ([ROOT / "swarmsim" / f"{name}.py"] if (ROOT / "swarmsim" / f"{name}.py").exists()
              else (ROOT / "swarmsim" / name).rglob("*.py"))
)
FORBIDDEN_CORE_CALLS = {"open", "print", "input", "Path", "breakpoint"}
FORBIDDEN_CORE_METHODS = {"read_text", "write_text", "read_bytes", "write_bytes", "tofile", "savefig"}
FORBIDDEN_NP_IO = {"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt", "genfromtxt", "fromfile",
                   "memmap"}
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ""}
#: The rules of pyproject.toml's ruff section that keep YAML safe and random state seeded.
SAFETY_RULES = "S506,TID251,NPY002"


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _dotted(node: ast.AST) -> str | None:
    """``np.random.seed`` -> 'np.random.seed' for Name/Attribute chains, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id, *reversed(parts)])
    return None


class _Scanner(ast.NodeVisitor):
    """Collects (line, function, text) findings, tracking the enclosing function's name."""

    def __init__(self):
        self.stack: list[str] = []
        self.calls: list[tuple[int, str, str, ast.Call]] = []
        self.attributes: list[tuple[int, str, str]] = []
        self.methods: list[tuple[int, str]] = []  # (line, attr) of every call `<anything>.attr(...)`

    def _func(self) -> str:
        """The enclosing functions, outermost first, joined by '/' ('<module>' at top level)."""
        return "/".join(self.stack) if self.stack else "<module>"

    def visit_FunctionDef(self, node):
        self.stack.append(node.name)
        self.generic_visit(node)
        self.stack.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Call(self, node):
        name = _dotted(node.func)
        if name is not None:
            self.calls.append((node.lineno, self._func(), name, node))
        if isinstance(node.func, ast.Attribute):
            self.methods.append((node.lineno, node.func.attr))
        self.generic_visit(node)

    def visit_Attribute(self, node):
        name = _dotted(node)
        if name is not None:
            self.attributes.append((node.lineno, self._func(), name))
        self.generic_visit(node)


def _scan(path: Path) -> _Scanner:
    scanner = _Scanner()
    scanner.visit(_tree(path))
    return scanner



def core_io(path: Path) -> list[str]:
    """File and console I/O calls in a file."""
    scanner = _scan(path)
    bad = []
    for line, _, name, _ in scanner.calls:
        head, _, attr = name.rpartition(".")
        if not head and name in FORBIDDEN_CORE_CALLS:
            bad.append(f"{line}: {name}(")
        if head in ("np", "numpy") and attr in FORBIDDEN_NP_IO:
            bad.append(f"{line}: {name}(")
        if head in ("os", "sys", "shutil", "io", "pathlib"):
            bad.append(f"{line}: {name}(")
    for line, attr in scanner.methods:
        if attr in FORBIDDEN_CORE_METHODS:
            bad.append(f"{line}: .{attr}(")
    for line, _, name in scanner.attributes:
        if name in ("sys.stdout", "sys.stderr", "sys.stdin"):
            bad.append(f"{line}: {name}")
    return bad



def test_core_sources_found():
    assert all(p.exists() for p in CORE)
    assert {p.stem for p in CORE} >= {"world", "physics", "radio", "decision", "commsmap", "simulation", "outcomes"}


@pytest.mark.parametrize("path", CORE, ids=_rel)
def test_core_does_no_io(path):
    bad = core_io(path)
    assert not bad, f"{_rel(path)} (core) does I/O: {bad}"


def test_the_io_scanner_catches_what_it_should(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text("from pathlib import Path\nimport numpy as np\n"
                      "def f():\n    open('x').read()\n    Path('p').write_text('')\n    np.save('a', 1)\n"
                      "    return np.asarray([1]).sum()\n")
    assert len(core_io(sample)) == 4  # open, Path, .write_text, np.save


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` over the packages under ``root`` with the contracts of ``root/pyproject.toml``."""
    exe = Path(sys.executable).with_name("lint-imports")
    return subprocess.run([str(exe), "--no-cache", "--no-logo"], cwd=root, capture_output=True, text=True,
                          timeout=300, env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root)})


def test_import_contracts_are_kept():
    proc = _lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def test_import_contracts_can_fail(tmp_path):
    """A copy of the sources in which the world reads YAML through the loader, and the
    kernels import json: each contract is broken, and the report names the chain."""
    for folder in ("swarmsim", "viewer"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    world = tmp_path / "swarmsim" / "world.py"
    world.write_text(world.read_text() + "\n\ndef _x():\n    from swarmsim.scenario import read_yaml\n\n"
                     "    return read_yaml\n")
    kernel = tmp_path / "swarmsim" / "kernels" / "radio.py"
    kernel.write_text("import json  # noqa\n" + kernel.read_text())
    proc = _lint_imports(tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "2 broken" in proc.stdout
    assert "swarmsim.world -> swarmsim.scenario" in proc.stdout and "is not allowed to import yaml" in proc.stdout
    assert "swarmsim.kernels.radio -> json" in proc.stdout


def _ruff(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("ruff")
    return subprocess.run([str(exe), "check", "--no-cache", "--config", str(ROOT / "pyproject.toml"),
                           "--select", SAFETY_RULES, "--output-format", "concise", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=300)


def test_yaml_is_read_safely_and_random_state_is_seeded():
    """ruff's S506, TID251 and NPY002 over the whole repository (the determinism checker's one
    deliberate use of the global state carries its own ``noqa``)."""
    proc = _ruff("swarmsim", "viewer", "scripts", "benchmarks", "tests")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_safety_rules_catch_what_they_should(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import random\nimport numpy as np\nimport yaml\nfrom yaml import FullLoader\n\n\n"
        "def f(text):\n    np.random.seed(1)\n    random.shuffle([1])\n    yaml.load(text, Loader=yaml.Loader)\n"
        "    yaml.unsafe_load(text)\n    yaml.full_load(text, FullLoader)\n"
        "    return np.random.default_rng(1).random() + yaml.safe_load(text)\n"
    )
    proc = _ruff(str(sample), cwd=tmp_path)
    found = [line.split(": ", 1)[1].split(" ", 1)[0] for line in proc.stdout.splitlines() if "sample.py:" in line]
    assert proc.returncode == 1
    # random, FullLoader; np.random.seed; yaml.load + yaml.Loader; unsafe_load; full_load (safe_load and a Generator pass)
    assert sorted(found) == sorted(["TID251", "TID251", "NPY002", "S506", "TID251", "TID251", "TID251", "TID251"]), proc.stdout


def test_the_repository_cites_no_outside_specification():
    """docs/model.md is the specification a reader has: no file cites the steering notes' spec
    document or its numbered sections."""
    cited = re.compile(r"\b" + "SP" + r"EC\b|" + "shared" + r"/\w")
    files = [ROOT / "README.md", *(p for folder in ("swarmsim", "viewer", "tests", "docs", "scripts", "benchmarks",
                                                    "scenarios", ".ci")
                                   for p in (ROOT / folder).rglob("*") if p.is_file() and p.suffix in TEXT_SUFFIXES)]
    bad = [f"{_rel(p)}:{n}" for p in files for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
           if cited.search(line)]
    assert not bad, f"cites a document outside the repository: {bad}"


def test_the_architecture_table_lists_every_module():
    """docs/architecture.md names every module of swarmsim/ and viewer/ (a subpackage's modules
    in its package's row), so a new module comes with its line."""
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip(): line for line in doc.splitlines() if line.startswith("| `")}
    missing = []
    for path in sorted(p for folder in ("swarmsim", "viewer") for p in (ROOT / folder).rglob("*.py")):
        rel = path.relative_to(ROOT)
        if len(rel.parts) == 2:
            if not any(f"`{rel.as_posix()}`" in key or f"`{rel.name}`" in key for key in rows):
                missing.append(rel.as_posix())
        else:
            row = next((line for key, line in rows.items() if f"`{rel.parent.as_posix()}/`" in key), "")
            if path.stem != "__init__" and f"`{path.stem}`" not in row:
                missing.append(rel.as_posix())
    assert not missing, f"docs/architecture.md has no line for {missing}"


def test_no_module_is_over_400_lines():
    long = {_rel(p): n for p in sorted((ROOT / "swarmsim").rglob("*.py")) + sorted((ROOT / "viewer").rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 400}
    assert not long, f"modules over 400 lines: {long}"
