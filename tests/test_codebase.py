"""Static checks over the source: safe YAML only, no global random generators, a pure core.

These read the code (with :mod:`ast`, so comments and docstrings never count) rather
than run it:

- nowhere in ``swarmsim/`` or ``viewer/`` is YAML read with a non-safe loader;
- nowhere there is the global ``numpy.random`` state or the ``random`` module used
  (only ``default_rng``, ``Generator``, ``SeedSequence`` and the bit-generator types
  are allowed), except the determinism checker's one function whose job is to
  disturb that global state;
- the core modules (world, dynamics, physics, radio, decision, strategies, commsmap,
  forgetting, sklearn_kernel, planners, simulation, outcomes, diagnostics and the
  compiled kernels) import
  nothing from viser, yaml, argparse, the CLI or other I/O layers, and do no file
  or console I/O (``swarmsim/jit.py``, the compiler's configuration with its cache
  directory and its notice on stderr, is not core).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = sorted(p for folder in ("swarmsim", "viewer") for p in (ROOT / folder).rglob("*.py"))
CORE_NAMES = ("world", "dynamics", "physics", "radio", "decision", "strategies", "commsmap", "forgetting",
              "sklearn_kernel", "planners", "simulation", "outcomes", "diagnostics", "kernels")
CORE = sorted(
    p for name in CORE_NAMES
    for p in ([ROOT / "swarmsim" / f"{name}.py"] if (ROOT / "swarmsim" / f"{name}.py").exists()
              else (ROOT / "swarmsim" / name).rglob("*.py"))
)

UNSAFE_YAML = {"load", "load_all", "unsafe_load", "unsafe_load_all", "full_load", "full_load_all"}
UNSAFE_LOADERS = {"Loader", "UnsafeLoader", "FullLoader", "Unsafe", "CLoader", "CUnsafeLoader", "CFullLoader"}
ALLOWED_NP_RANDOM = {"default_rng", "Generator", "SeedSequence", "BitGenerator", "PCG64", "PCG64DXSM",
                     "Philox", "SFC64", "MT19937"}
# (file relative to the repo, function): the only places allowed to touch global random state.
GLOBAL_RANDOM_ALLOWED = {("swarmsim/check.py", "disturbed_global_random")}

FORBIDDEN_CORE_IMPORTS = {"viser", "yaml", "argparse", "viewer", "pathlib", "tempfile", "shutil", "csv", "pickle",
                          "subprocess", "socket", "io", "matplotlib", "tqdm", "PIL", "ray", "json",
                          "swarmsim.cli", "swarmsim.io", "swarmsim.mapfile", "swarmsim.batch", "swarmsim.sweep",
                          "swarmsim.plots", "swarmsim.check", "swarmsim.runner", "swarmsim.executors",
                          "swarmsim.results"}
FORBIDDEN_CORE_CALLS = {"open", "print", "input", "Path", "breakpoint"}
FORBIDDEN_CORE_METHODS = {"read_text", "write_text", "read_bytes", "write_bytes", "tofile", "savefig"}
FORBIDDEN_NP_IO = {"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt", "genfromtxt", "fromfile",
                   "memmap"}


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
        self.imports: list[tuple[int, str, str]] = []  # (line, module, imported name or '')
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

    def visit_Import(self, node):
        for alias in node.names:
            self.imports.append((node.lineno, alias.name, ""))

    def visit_ImportFrom(self, node):
        for alias in node.names:
            self.imports.append((node.lineno, node.module or "", alias.name))


def _scan(path: Path) -> _Scanner:
    scanner = _Scanner()
    scanner.visit(_tree(path))
    return scanner


def test_product_sources_found():
    assert len(PRODUCT) > 10 and all(p.exists() for p in CORE)
    assert {p.stem for p in CORE} >= {"world", "physics", "radio", "decision", "commsmap", "simulation", "outcomes"}


def unsafe_yaml(path: Path) -> list[str]:
    """Calls of non-safe YAML loaders in a file."""
    scanner = _scan(path)
    bad = []
    for line, _, name, call in scanner.calls:
        head, _, attr = name.rpartition(".")
        if head == "yaml" and attr in UNSAFE_YAML:
            # yaml.load(..., Loader=<a SafeLoader>) would be safe, but keep it simple: never call it.
            bad.append(f"{line}: {name}(")
        for kw in call.keywords:
            if kw.arg == "Loader" and (_dotted(kw.value) or "").rpartition(".")[2] in UNSAFE_LOADERS:
                bad.append(f"{line}: Loader={_dotted(kw.value)}")
    for line, module, name in scanner.imports:
        if module == "yaml" and (name in UNSAFE_YAML or name in UNSAFE_LOADERS):
            bad.append(f"{line}: from yaml import {name}")
    return bad


def _allowed(rel: str, func: str) -> bool:
    return any((rel, f) in GLOBAL_RANDOM_ALLOWED for f in func.split("/"))


def global_random(path: Path, rel: str) -> list[str]:
    """Uses of the global numpy.random state or the random module in a file."""
    scanner = _scan(path)
    bad = []
    for line, func, name in scanner.attributes:
        parts = name.split(".")
        if len(parts) >= 3 and parts[0] in ("np", "numpy") and parts[1] == "random":
            if parts[2] not in ALLOWED_NP_RANDOM and not _allowed(rel, func):
                bad.append(f"{line}: {'.'.join(parts[:3])}")
    for line, func, name, _ in scanner.calls:
        parts = name.split(".")
        if len(parts) == 2 and parts[0] == "random" and not _allowed(rel, func):
            bad.append(f"{line}: {name}(")
    for line, module, name in scanner.imports:
        if module == "numpy.random" and name not in ALLOWED_NP_RANDOM:
            bad.append(f"{line}: from numpy.random import {name}")
        if module == "random" and name:
            bad.append(f"{line}: from random import {name}")
        if module == "random" and not name and rel not in {f for f, _ in GLOBAL_RANDOM_ALLOWED}:
            bad.append(f"{line}: import random")
    return sorted(set(bad))


def test_the_random_allowlist_is_still_needed():
    """Each allowlisted function exists and really touches global state (else drop it from the list)."""
    for rel, func in GLOBAL_RANDOM_ALLOWED:
        scanner = _scan(ROOT / rel)
        used = {name for _, f, name, _ in scanner.calls if func in f.split("/")}
        assert any(n.startswith(("random.", "np.random.")) for n in used), (rel, func)


def core_imports(path: Path) -> list[str]:
    """Imports of I/O, UI or CLI layers in a file."""
    scanner = _scan(path)
    bad = []
    for line, module, name in scanner.imports:
        full = f"{module}.{name}" if name else module
        for forbidden in FORBIDDEN_CORE_IMPORTS:
            if module == forbidden or module.startswith(forbidden + ".") or full == forbidden:
                bad.append(f"{line}: {full}")
        if module == "os" or (module == "" and name == "os"):
            bad.append(f"{line}: os")
    return bad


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


@pytest.mark.parametrize("path", PRODUCT, ids=_rel)
def test_yaml_is_only_read_safely(path):
    bad = unsafe_yaml(path)
    assert not bad, f"{_rel(path)} reads YAML unsafely: {bad}"


@pytest.mark.parametrize("path", PRODUCT, ids=_rel)
def test_no_global_random_state(path):
    bad = global_random(path, _rel(path))
    assert not bad, f"{_rel(path)} uses global random state: {bad}"


@pytest.mark.parametrize("path", CORE, ids=_rel)
def test_core_imports_no_io_layers(path):
    bad = core_imports(path)
    assert not bad, f"{_rel(path)} (core) imports an I/O layer: {bad}"


@pytest.mark.parametrize("path", CORE, ids=_rel)
def test_core_does_no_io(path):
    bad = core_io(path)
    assert not bad, f"{_rel(path)} (core) does I/O: {bad}"


def test_core_import_pulls_in_no_ui_or_cli():
    """At run time too: importing the whole core loads no viewer, CLI, plotting or progress bars."""
    code = (
        "import sys\n"
        "import swarmsim.simulation, swarmsim.strategies, swarmsim.planners\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('viser', 'viewer', 'matplotlib', 'tqdm', 'ray', 'PIL') or m in ('swarmsim.cli', 'swarmsim.batch', "
        "'swarmsim.io', 'swarmsim.mapfile', 'swarmsim.sweep', 'swarmsim.plots', 'swarmsim.check'))\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "", f"core import loaded: {proc.stdout.strip()}"


def test_scanner_catches_what_it_should(tmp_path):
    """The checks themselves: a file with every forbidden pattern is flagged by each test."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import random\nimport numpy as np\nimport yaml\nfrom pathlib import Path\n"
        "def f(text):\n"
        "    np.random.seed(1)\n    x = np.random.rand(3)\n    random.shuffle([1])\n"
        "    yaml.load(text, Loader=yaml.Loader)\n    open('x').read()\n    Path('p').write_text('')\n"
        "    rng = np.random.default_rng(1)\n    return rng.random()\n"
    )
    s = _scan(sample)
    calls = {name for _, _, name, _ in s.calls}
    assert {"np.random.seed", "np.random.rand", "random.shuffle", "yaml.load", "open"} <= calls
    attrs = {name for _, _, name in s.attributes}
    assert "np.random.default_rng" in attrs and "np.random.seed" in attrs
    # `rng.random()` is a Generator method, not the random module.
    assert not any(n == "random.random" for n in calls)
    assert len(global_random(sample, "sample.py")) == 4  # import random, seed, rand, random.shuffle
    assert unsafe_yaml(sample)
    assert core_imports(sample) == ["3: yaml", "4: pathlib.Path"]
    assert len(core_io(sample)) == 3  # open, Path, .write_text
    # The allowlist is per file *and* function: the same code elsewhere is flagged.
    assert global_random(sample, "swarmsim/check.py")
