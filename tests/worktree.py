"""The state of a git working tree: what the test suite must leave as it found it."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path


def worktree_state(root: Path) -> dict[str, str] | None:
    """Every path git reports as changed or untracked under ``root``, with a digest of its content.

    Untracked files are listed one by one and ignored files are left out, so caches
    that ``.gitignore`` covers do not count. The digest makes a further change to a
    file that was already modified count too. None when ``root`` is not a git checkout.
    """
    if shutil.which("git") is None:
        return None
    proc = subprocess.run(["git", "-C", str(root), "status", "--porcelain=v1", "-z", "--untracked-files=all"],
                          capture_output=True, check=False)
    if proc.returncode != 0:
        return None
    state: dict[str, str] = {}
    entries = iter(proc.stdout.decode("utf-8", "surrogateescape").split("\0"))
    for entry in entries:
        if not entry:
            continue
        status, path = entry[:2], entry[3:]
        if status[0] in "RC":
            next(entries, None)  # the rename's or copy's source path
        file = root / path
        if file.is_file():
            digest = hashlib.sha256(file.read_bytes()).hexdigest()[:16]
        else:
            digest = "missing" if not file.exists() else "not a file"
        state[path] = f"{status} {digest}"
    return state


def describe_difference(before: dict[str, str], after: dict[str, str]) -> str:
    """The paths whose state differs, one phrase each."""
    changed = sorted(set(before) | set(after))
    return "; ".join(f"{p}: {before.get(p, 'clean')} -> {after.get(p, 'clean')}" for p in changed
                     if before.get(p) != after.get(p))
