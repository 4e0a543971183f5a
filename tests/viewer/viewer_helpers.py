"""Helpers shared by the viewer tests: paths, free ports, the ``swarmsim serve`` command line, waiting, pages."""

import signal
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "continuous.yaml"
VIEWPORT = {"width": 1280, "height": 720}  # the browser tests' window, unless one says otherwise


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


def wait_until(predicate, timeout: float, what: str, interval: float = 0.1):
    """``predicate()``'s first true value within ``timeout`` seconds; else the test fails, naming ``what``."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = predicate()
        if last:
            return last
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


@contextmanager
def opened(browser, url: str, viewport: dict | None = None):
    """A page of ``viewport`` (1280 x 720 unless given) on ``url``, once its readout is shown."""
    page = browser.new_page(viewport=viewport or VIEWPORT)
    try:
        page.goto(url, wait_until="domcontentloaded", timeout=60_000)
        page.wait_for_selector("canvas", state="attached", timeout=60_000)
        page.wait_for_selector("[data-readout]", timeout=60_000)
        yield page
    finally:
        page.close()
