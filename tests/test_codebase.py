"""Rules over the source: one direction for every import, safe YAML only, no global random
generators, a pure core.

- ``lint-imports`` (the contracts in pyproject.toml's ``[tool.importlinter]``), on a copy
  of the sources in the installed layout (``viewer/`` as ``swarmsim/viewer/``): every
  layer imports only the layers below it (the layers contract, over the whole package),
  and the core (the modules its forbidden contract names, the one list of them) imports
  nothing of YAML, the viewer, plotting, progress bars, Ray or images, not even through
  another module;
- here, with grimp (import-linter's graph, counting imports inside functions and
  ``TYPE_CHECKING`` blocks): the package's import graph has no cycle, and the core imports
  no file, process, network or command-line module of the standard library itself;
- ruff's S506 and TID251 (banned: every non-safe YAML loader, the ``random`` module) and
  NPY002 (the global ``numpy.random`` state), configured in pyproject.toml;
- here, with :mod:`ast` (so comments and docstrings never count): the core does no file
  or console I/O (``swarmsim/jit.py``, the compiler's configuration with its cache
  directory and its notice on stderr, is not core).
"""

from __future__ import annotations

import ast
import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10: pytest's own TOML reader
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
#: The core's modules (``config``, ``layouts``, ...): the source modules of pyproject.toml's
#: forbidden contract, the one place that names them.
CORE_NAMES = tuple(name.removeprefix("swarmsim.") for contract in PYPROJECT["tool"]["importlinter"]["contracts"]
                   if contract["type"] == "forbidden" for name in contract["source_modules"])
#: What the core never imports itself (through jit, which keeps the compiler's cache directory, it may).
FORBIDDEN_CORE_STDLIB = ("argparse", "csv", "io", "json", "os", "pathlib", "pickle", "shutil", "socket",
                         "subprocess", "tempfile")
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


def _installed_copy(tmp_path: Path) -> Path:
    """A copy of the sources as they install (``viewer/`` as ``swarmsim/viewer/``) and of
    pyproject.toml, under ``tmp_path/src``: what the import graph is read from."""
    root = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "swarmsim", root / "swarmsim", ignore=ignore)
    shutil.copytree(ROOT / "viewer", root / "swarmsim" / "viewer", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", root)
    return root


def _isolated(root: Path) -> dict[str, str]:
    """An environment in which ``import swarmsim`` finds the copy under ``root``."""
    return {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root)}


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` over the package under ``root`` with the contracts of ``root/pyproject.toml``."""
    exe = Path(sys.executable).with_name("lint-imports")
    return subprocess.run([str(exe), "--no-cache", "--no-logo"], cwd=root, capture_output=True, text=True,
                          timeout=300, env=_isolated(root))


#: Run in a child whose ``swarmsim`` is a copy: the package's import cycles (strongly connected
#: components of grimp's graph, which counts imports in functions and TYPE_CHECKING blocks) and
#: the forbidden standard-library modules each core module imports directly, as JSON.
_GRAPH_FACTS = textwrap.dedent("""
    import json, sys
    import grimp

    core, forbidden = json.loads(sys.argv[1])
    graph = grimp.build_graph("swarmsim", include_external_packages=True, cache_dir=None)
    inside = sorted(m for m in graph.modules if m == "swarmsim" or m.startswith("swarmsim."))
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
            if w not in inside:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.find_modules_directly_imported_by(v):
                cycles.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for module in inside:
        if module not in index:
            visit(module)
    core_modules = [m for m in inside if any(m == c or m.startswith(c + ".") for c in core)]
    stdlib = sorted(f"{m} -> {w}" for m in core_modules for w in graph.find_modules_directly_imported_by(m)
                    if w.split(".")[0] in forbidden)
    print(json.dumps({"modules": len(inside), "cycles": sorted(cycles), "core_stdlib": stdlib}))
""")


def _graph_facts(root: Path) -> dict:
    arg = json.dumps([[f"swarmsim.{n}" for n in CORE_NAMES], list(FORBIDDEN_CORE_STDLIB)])
    proc = subprocess.run([sys.executable, "-c", _GRAPH_FACTS, arg], cwd=root, capture_output=True, text=True,
                          timeout=300, env=_isolated(root))
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_import_contracts_are_kept(tmp_path):
    proc = _lint_imports(_installed_copy(tmp_path))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def test_import_contracts_can_fail(tmp_path):
    """A copy in which the world reads YAML through the loader, inside a function: both
    contracts are broken (a layer imports one above it; the core reaches yaml), and the
    report names the chain."""
    root = _installed_copy(tmp_path)
    world = root / "swarmsim" / "world.py"
    world.write_text(world.read_text() + "\n\ndef _x():\n    from swarmsim.scenario import read_yaml\n\n"
                     "    return read_yaml\n")
    proc = _lint_imports(root)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "2 broken" in proc.stdout
    assert "swarmsim.world -> swarmsim.scenario" in proc.stdout and "is not allowed to import yaml" in proc.stdout


def test_the_import_graph_has_no_cycle_and_the_core_imports_no_io_module(tmp_path):
    facts = _graph_facts(_installed_copy(tmp_path))
    assert facts["modules"] > 60  # the whole package, the viewer included
    assert facts["cycles"] == [], f"import cycles: {facts['cycles']}"
    assert facts["core_stdlib"] == [], f"the core imports a file, process or command-line module: {facts['core_stdlib']}"


def test_a_cycle_and_a_core_io_import_are_found(tmp_path):
    """The same check on a copy in which the random streams import the command line inside a
    function, and a kernel imports json under TYPE_CHECKING."""
    root = _installed_copy(tmp_path)
    rng = root / "swarmsim" / "rng.py"
    rng.write_text(rng.read_text() + "\n\ndef _x():\n    from swarmsim import cli\n\n    return cli\n")
    kernel = root / "swarmsim" / "kernels" / "radio.py"
    kernel.write_text("from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    import json  # noqa\n"
                      + kernel.read_text())
    facts = _graph_facts(root)
    assert any({"swarmsim.rng", "swarmsim.cli"} <= set(cycle) for cycle in facts["cycles"]), facts["cycles"]
    assert facts["core_stdlib"] == ["swarmsim.kernels.radio -> json"]


def test_the_packages_installed_are_the_package_folders():
    """pyproject.toml's package list (the viewer's folder mapped to swarmsim.viewer, the shipped
    scenarios' to swarmsim.scenarios) names every package folder, so a new subpackage is installed too."""
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "swarmsim").rglob("__init__.py")}
    found |= {"swarmsim." + ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "viewer").rglob("__init__.py")}
    found.add("swarmsim.scenarios")  # scenarios/__init__.py
    setuptools = PYPROJECT["tool"]["setuptools"]
    assert set(setuptools["packages"]) == found
    assert setuptools["package-dir"] == {"swarmsim.viewer": "viewer", "swarmsim.scenarios": "scenarios"}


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


def test_the_architecture_core_table_is_the_core():
    """docs/architecture.md's core table lists the modules of the core contract, no other."""
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = doc.split("\nCore ", 1)[1].split("\nAround the core", 1)[0]
    named = {m.group(1) for line in table.splitlines() if (m := re.match(r"\| `swarmsim/(\w+)(?:\.py|/)`", line))}
    assert named == set(CORE_NAMES)


def test_no_module_is_over_400_lines():
    long = {_rel(p): n for p in sorted((ROOT / "swarmsim").rglob("*.py")) + sorted((ROOT / "viewer").rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 400}
    assert not long, f"modules over 400 lines: {long}"
