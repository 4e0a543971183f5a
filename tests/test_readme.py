"""README's two commands stay true: CI runs the very test command README gives."""

import re
from pathlib import Path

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
