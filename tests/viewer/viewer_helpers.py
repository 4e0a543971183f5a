"""Helpers shared by the viewer tests: paths, free ports, the ``swarmsim serve`` command line."""

import socket
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "continuous.yaml"


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def swarmsim_command(*args: str) -> list[str]:
    """The installed ``swarmsim`` command line, run with this interpreter."""
    return [sys.executable, "-m", "swarmsim", *args]


def serve_command(*args: str) -> list[str]:
    """``swarmsim serve ARGS`` as a subprocess command line."""
    return swarmsim_command("serve", *args)
