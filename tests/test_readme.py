"""README's two commands stay true: CI runs the very test command README gives."""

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


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The API example of the README, shortened to a few steps, really runs."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.+?)\n```", text, re.S).group(1)
    code = code.replace("while not sim.done:\n    sim.step()", "for _ in range(50):\n    sim.step()")
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["snap"].t == 50


def test_readme_python_example_pastes_into_an_interactive_prompt(monkeypatch):
    """Pasted line by line into ``python``, every statement runs (a block needs a blank line after it)."""
    import code

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    snippet = re.search(r"```python\n(.+?)\n```", text, re.S).group(1)
    snippet = snippet.replace("while not sim.done:", "while sim.t < 20:")
    monkeypatch.chdir(ROOT)
    console = code.InteractiveConsole()
    errors = []
    console.showsyntaxerror = lambda *args, **kwargs: errors.append("syntax error")
    console.showtraceback = lambda *args, **kwargs: errors.append("exception")
    for line in snippet.splitlines():
        console.push(line)
    console.push("")
    assert not errors, f"pasting README's example into a Python prompt fails: {errors}"
    assert console.locals["snap"].t == 20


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
