"""End to end: ``swarmsim serve`` in a subprocess, driven through its GUI by headless Chromium.

Playwright's Python sync API drives Debian's Chromium (no browser download). With
``SWARMSIM_REQUIRE_BROWSER=1`` (set by ``.ci/run``) a missing browser is a failure;
otherwise the test skips and says why. The same test writes ``docs/img/viewer.png``,
the screenshot of the README.
"""

import io
import os
import queue
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from viewer_helpers import REPO, SCENARIO, free_port, serve_command

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("SWARMSIM_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
SCREENSHOT = REPO / "docs" / "img" / "viewer.png"
TIMESTEP = re.compile(r"timestep (\d+) of (\d+)")


def _unavailable(reason: str):
    if os.environ.get("SWARMSIM_REQUIRE_BROWSER") == "1":
        pytest.fail(f"SWARMSIM_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(f"browser test skipped: {reason} (set SWARMSIM_REQUIRE_BROWSER=1 to make this a failure)")


@pytest.fixture(scope="module")
def browser():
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


@pytest.fixture(scope="module")
def served():
    """``swarmsim serve`` on a free port; yields its URL, then stops it with Ctrl-C (SIGINT)."""
    port = free_port()
    proc = subprocess.Popen(serve_command(str(SCENARIO), "--port", str(port), "--seed", "1"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    url = None
    end = time.monotonic() + 60
    try:
        while url is None and time.monotonic() < end:
            try:
                line = lines.get(timeout=1.0)
            except queue.Empty:
                if proc.poll() is not None:
                    pytest.fail(f"swarmsim serve exited with {proc.returncode}: {proc.stderr.read()}")
                continue
            if line.startswith("swarmsim viewer: "):
                url = line.split()[2]
        assert url == f"http://127.0.0.1:{port}/"
        yield url
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        err = proc.stderr.read()
        assert code == 0, err
        assert "Traceback" not in err, err


def _timestep(page) -> int | None:
    """The timestep readout as the page shows it."""
    readout = page.get_by_text(TIMESTEP).first
    if readout.count() == 0:
        return None
    match = TIMESTEP.search(readout.inner_text())
    return int(match.group(1)) if match else None


def _wait(predicate, timeout: float, what: str, interval: float = 0.1):
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = predicate()
        if last:
            return last
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


def _pixel_stats(png: bytes) -> tuple[float, int]:
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.float64)
    colours = len(np.unique(image.reshape(-1, 3).astype(np.uint8), axis=0))
    return float(image.var()), colours


def test_pause_step_advances_exactly_one_and_screenshot(browser, served):
    page = browser.new_page(viewport={"width": 1400, "height": 820})
    try:
        page.goto(served, wait_until="domcontentloaded", timeout=60_000)
        page.wait_for_selector("canvas", state="attached", timeout=60_000)
        # The run plays on its own; let it go on a little so that the picture has something in it.
        _wait(lambda: (_timestep(page) or 0) >= 40, 90, "the run to reach timestep 40")

        # Show the true communication quality (the layer selector is a Mantine select).
        page.get_by_label("Layer").click()
        page.get_by_role("option", name="true comm. quality").click()

        page.get_by_role("button", name="Pause").click()
        before = None

        def settled():
            nonlocal before
            now = _timestep(page)
            stable = now is not None and now == before
            before = now
            return stable

        _wait(settled, 20, "the timestep to stop changing after Pause", interval=0.6)
        t0 = before
        page.get_by_role("button", name="Step").click()
        _wait(lambda: _timestep(page) != t0, 20, "the timestep to change after Step")
        time.sleep(1.0)
        assert _timestep(page) == t0 + 1, "Step must advance the paused run by exactly one timestep"

        # Screenshot: dismiss viser's "software WebGL" notice, give the gallery a moment to refresh.
        for close in page.locator(".mantine-Notification-closeButton").all():
            try:
                close.click(timeout=2000)
            except Exception:
                pass
        time.sleep(2.5)
        canvas_png = page.locator("canvas").first.screenshot()
        variance, colours = _pixel_stats(canvas_png)
        assert variance > 200 and colours > 50, f"the canvas looks blank (variance {variance:.0f}, {colours} colours)"
        SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(SCREENSHOT))
        assert SCREENSHOT.stat().st_size > 10_000
        assert _timestep(page) == t0 + 1  # still paused: nothing but the user moves the run
    finally:
        page.close()


def test_two_browsers_show_the_same_timestep(browser, served):
    pages = [browser.new_page(viewport={"width": 1000, "height": 700}) for _ in range(2)]
    try:
        for page in pages:
            page.goto(served, wait_until="domcontentloaded", timeout=60_000)
        _wait(lambda: all(_timestep(p) is not None for p in pages), 60, "both pages to show a timestep")
        pages[0].get_by_role("button", name="Pause").click()
        values = []

        def agree():
            values.append([_timestep(p) for p in pages])
            return len(values) >= 3 and values[-1] == values[-2] == values[-3] and values[-1][0] == values[-1][1]

        _wait(agree, 20, "both pages to settle on one timestep", interval=0.4)
        t = values[-1][0]
        pages[1].get_by_role("button", name="Step").click()
        _wait(lambda: [_timestep(p) for p in pages] == [t + 1, t + 1], 20, "both pages to show the step")
        pages[1].close()  # a browser closing does not disturb the run or the other browser
        pages[0].get_by_role("button", name="Step").click()
        _wait(lambda: _timestep(pages[0]) == t + 2, 20, "the remaining page to show the next step")
    finally:
        for page in pages:
            if not page.is_closed():
                page.close()
