"""Helpers shared by the viewer tests: paths, free ports, the ``swarmsim serve`` command line."""

import signal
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


def sigint_as_default() -> None:
    """``preexec_fn`` of a server the test stops with Ctrl-C: SIGINT back to its default.

    A shell runs a background job with SIGINT ignored, the child inherits that, and Python then
    never raises KeyboardInterrupt: the suite started with ``&`` would see every Ctrl-C ignored.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def serve_command(*args: str) -> list[str]:
    """``swarmsim serve ARGS`` as a subprocess command line."""
    return swarmsim_command("serve", *args)
