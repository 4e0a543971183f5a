"""README's two commands stay true: CI runs the very test command README gives."""

import code
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```bash\n(.+?)\n```", text)


def test_readme_opens_with_serve_then_test_command():
    first, second = _commands()[:2]
    assert "swarmsim serve scenarios/continuous.yaml" in first
    assert "pip install" in first
    assert "pytest" in second and "pip install" in second


def test_ci_runs_readme_test_command_verbatim():
    second = _commands()[1]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert second in ci.splitlines()


@pytest.mark.slow
def test_readme_python_example_pastes_into_an_interactive_prompt(monkeypatch, tmp_path):
    """README's API example, pasted as written line by line into ``python`` in an empty folder (it
    loads a shipped scenario by name), runs without an error.

    A block needs a blank line after it at a prompt; the example runs a whole run to the end.
    """
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    snippet = re.search(r"```python\n(.+?)\n```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    console, errors = _pasted(snippet)
    assert not errors, f"pasting README's example into a Python prompt fails: {errors}"
    sim = console.locals["sim"]
    assert sim.done and console.locals["snap"].t == sim.t
    assert console.locals["mean"].shape == (1, 2)  # robot 0, two points


def _pasted(snippet: str):
    """``snippet`` pasted line by line into a Python prompt: the console, and what went wrong."""
    console = code.InteractiveConsole()
    errors = []
    console.showsyntaxerror = lambda *args, **kwargs: errors.append("syntax error")
    console.showtraceback = lambda *args, **kwargs: errors.append("exception")
    for line in snippet.splitlines():
        console.push(line)
    console.push("")
    return console, errors


@pytest.mark.slow
def test_readme_dataframe_example_makes_its_folder_and_plots_from_it(monkeypatch, tmp_path):
    """README's second Python example (results as DataFrames) runs as pasted, from any folder: it
    runs its own two-replicate batch into a temporary folder (here under tmp_path) and plots from it."""
    import tempfile

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    snippet = re.findall(r"```python\n(.+?)\n```", text, re.S)[1]
    monkeypatch.chdir(tmp_path)  # from anywhere, as the first example
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    console, errors = _pasted(snippet)
    assert not errors, f"pasting README's DataFrame example into a Python prompt fails: {errors}"
    out = console.locals["out"]
    assert out.startswith(str(tmp_path))
    assert list(console.locals["results"].replicate) == [0, 1]
    assert (Path(out) / "fraction_one.png").stat().st_size > 0


def _modules_with_examples() -> list[str]:
    names = []
    for path in sorted([*(ROOT / "swarmsim").rglob("*.py"), *(ROOT / "viewer").rglob("*.py")]):
        if ">>> " in path.read_text(encoding="utf-8"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


@pytest.mark.slow
@pytest.mark.parametrize("name", _modules_with_examples())
def test_docstring_examples_run_as_doctests(name, monkeypatch):
    """Every ``>>>`` example in a docstring gives the output it shows (run from the repository root)."""
    import doctest
    import importlib

    monkeypatch.chdir(ROOT)
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report: list[str] = []
    for test in doctest.DocTestFinder().find(module):
        runner.run(test, out=report.append)
    assert runner.tries > 0, f"{name}: no examples found"
    assert runner.failures == 0, "".join(report)


def test_readme_commands_write_their_outputs_where_git_ignores_them():
    """Following the README leaves no untracked file in the clone: every output path is ignored."""
    import shutil
    import subprocess

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    outputs = []
    for block in re.findall(r"```bash\n(.+?)\n```", text, re.S):
        for line in block.splitlines():
            if line.lstrip().startswith("swarmsim "):
                outputs += re.findall(r"--(?:trace|out) (\S+)", line)
    assert any(o.endswith(".csv") for o in outputs) and len(outputs) >= 3, outputs
    ignored = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", *outputs],
                             capture_output=True, text=True).stdout.split()
    assert sorted(ignored) == sorted(outputs), f"not ignored by .gitignore: {sorted(set(outputs) - set(ignored))}"
