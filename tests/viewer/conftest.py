"""Fixtures of the viewer tests: the scenario, an in-process viewer on a free port, headless Chromium."""

import os
from pathlib import Path

import pytest
from viewer_helpers import SCENARIO, free_port

CHROMIUM = os.environ.get("SWARMSIM_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def scenario():
    """The README's scenario, run without stopping at consensus (so a watched run never ends early)."""
    from swarmsim import load_scenario

    return load_scenario(SCENARIO, ["run.stop_at_consensus=false"])


@pytest.fixture
def app(scenario):
    """A viewer on a free loopback port at 2 steps per frame; it plays once a probe connects."""
    from swarmsim.viewer.server import ViewerApp

    viewer = ViewerApp(scenario, seed=11, port=free_port(), steps_per_frame=2, scenario_source=str(SCENARIO))
    try:
        yield viewer
    finally:
        viewer.close()


def _unavailable(reason: str):
    if os.environ.get("SWARMSIM_REQUIRE_BROWSER") == "1":
        pytest.fail(f"SWARMSIM_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(f"browser test skipped: {reason} (set SWARMSIM_REQUIRE_BROWSER=1 to make this a failure)")


@pytest.fixture(scope="module")
def browser():
    """Debian's Chromium through Playwright (no browser download); skips, or fails under
    ``SWARMSIM_REQUIRE_BROWSER=1``, when it is missing."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the playwright package is not installed (pip install -e '.[test]')")
    if not Path(CHROMIUM).exists():
        _unavailable(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    playwright = sync_playwright().start()
    try:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=60_000)
    except Exception as exc:
        playwright.stop()
        _unavailable(f"Chromium at {CHROMIUM} did not start: {' '.join(str(exc).split())[:300]}")
    try:
        yield chromium
    finally:
        chromium.close()
        playwright.stop()
