"""The test suite writes nothing into the clone: ``git status`` is the same after the run as before.

Tests write into pytest's ``tmp_path`` only. The state before the run is recorded by
``tests/conftest.py`` before the first test; the check below runs last (conftest moves it
to the end). Caches that ``.gitignore`` covers (``.pytest_cache``, ``__pycache__``, ...)
do not count.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from worktree import describe_difference, worktree_state

REPO = Path(__file__).resolve().parents[1]


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True)


def test_worktree_state_sees_every_kind_of_change(tmp_path):
    if worktree_state(REPO) is None:
        pytest.skip("git is not available or this is not a git checkout")
    _git(tmp_path, "init", "-q")
    (tmp_path / ".gitignore").write_text("cache/\n")
    (tmp_path / "tracked.txt").write_text("one\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "start")
    clean = worktree_state(tmp_path)
    assert clean == {}
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / "x.bin").write_bytes(b"ignored")
    assert worktree_state(tmp_path) == clean  # ignored files do not count
    (tmp_path / "new" / "deep").mkdir(parents=True)
    (tmp_path / "new" / "deep" / "file.png").write_bytes(b"png")
    untracked = worktree_state(tmp_path)
    assert list(untracked) == ["new/deep/file.png"]  # each untracked file, not just its folder
    (tmp_path / "tracked.txt").write_text("two\n")
    modified = worktree_state(tmp_path)
    assert modified["tracked.txt"].startswith(" M")
    (tmp_path / "tracked.txt").write_text("three\n")
    again = worktree_state(tmp_path)
    assert again != modified  # a further change to an already modified file counts
    assert "tracked.txt" in describe_difference(modified, again)
    (tmp_path / "tracked.txt").unlink()
    assert worktree_state(tmp_path)["tracked.txt"] == " D missing"


def test_suite_leaves_the_working_tree_unchanged(worktree_before):
    before = worktree_before
    if before is None:
        pytest.skip("git is not available or this is not a git checkout")
    after = worktree_state(REPO)
    assert after == before, f"the test suite changed the working tree: {describe_difference(before, after)}"
