"""End to end in headless Chromium: the viewer a newcomer meets.

Playwright's Python sync API drives Debian's Chromium (no browser download). With
``SWARMSIM_REQUIRE_BROWSER=1`` (set by ``.ci/run``) a missing browser is a failure;
otherwise the tests skip and say why. Checked: ``swarmsim serve`` keeps the run at
timestep 0 until the page connects; the readouts, run controls and legend are visible
at 1280 x 720 without scrolling and not covered; Pause then Step advances exactly one
step; after a mouse drag and the arrow keys the camera is still top-down; Replay gives
the same trajectory hash; ``swarmsim serve --from DIR --row K`` ends with row K's hash.
Screenshots go to pytest's tmp_path only (the README's is made by
``scripts/viewer_screenshot.py``).
"""

import csv
import io
import queue
import re
import signal
import subprocess
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
from viewer_helpers import (
    REPO,
    SCENARIO,
    VIEWPORT,
    free_port,
    opened,
    serve_command,
    sigint_as_default,
    swarmsim_command,
    wait_until,
)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TIMESTEP = re.compile(r"timestep (\d+) of (\d+)")


class Served:
    """A ``swarmsim serve`` process: its URL and the lines it has written to stderr so far."""

    def __init__(self, proc, url: str):
        self.proc, self.url, self.stderr = proc, url, []
        threading.Thread(target=lambda: [self.stderr.append(line) for line in proc.stderr], daemon=True).start()


@contextmanager
def served(*args: str):
    """``swarmsim serve ARGS`` on a free port, as a :class:`Served`; then stops it with Ctrl-C (SIGINT)."""
    port = free_port()
    proc = subprocess.Popen(preexec_fn=sigint_as_default, args=serve_command(*args, "--port", str(port)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    url, server = None, None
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
        server = Served(proc, url)
        yield server
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=60)  # a loaded machine takes a while; this checks the exit, not its speed
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        time.sleep(0.2)  # the stderr reader's last lines
        err = "".join(server.stderr) if server else proc.stderr.read()
        assert code == 0, err
        assert "Traceback" not in err, err


def _dismiss_notices(page) -> None:
    for close in page.locator(".mantine-Notification-closeButton").all():
        try:
            close.click(timeout=2000)
        except Exception:
            pass


def _timestep(page) -> int | None:
    """The timestep readout as the page shows it."""
    el = page.locator("[data-readout]")
    match = TIMESTEP.search(el.inner_text()) if el.count() else None
    return int(match.group(1)) if match else None


def _pixel_stats(png: bytes) -> tuple[float, int]:
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.float64)
    colours = len(np.unique(image.reshape(-1, 3).astype(np.uint8), axis=0))
    return float(image.var()), colours


# Finds an element (by CSS selector, a button by its text, or a control by its label) and, in the same
# instant, its box and whether a click at its centre would hit it: the panel's HTML is replaced at
# every frame, so a handle taken earlier may be gone by the time it is measured.
PLACE = """
([css, button, text]) => {
  let el = null;
  if (css) el = document.querySelector(css);
  else if (button) el = [...document.querySelectorAll('button')].find(b => b.innerText.trim() === button);
  else {  // a control by its label: the input the label is for
    const label = [...document.querySelectorAll('label')].find(e => e.innerText.replace(/\\s+/g, ' ').trim() === text);
    el = label && (document.getElementById(label.htmlFor) || label);
  }
  if (!el) return null;
  const r = el.getBoundingClientRect();
  const hit = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
  return {x: r.x, y: r.y, width: r.width, height: r.height, hit: el === hit || el.contains(hit)};
}
"""


def _visible_uncovered(page, what: str, css: str = "", button: str = "", text: str = "") -> None:
    """The element lies inside the 1280 x 720 viewport, and is what a click at its centre hits."""
    box = page.evaluate(PLACE, [css, button, text])
    assert box is not None and box["width"] > 0 and box["height"] > 0, f"{what} is not shown"
    assert box["x"] >= 0 and box["y"] >= 0, f"{what} is outside the window: {box}"
    assert box["x"] + box["width"] <= VIEWPORT["width"] + 0.5, f"{what} is cut off at the right: {box}"
    assert box["y"] + box["height"] <= VIEWPORT["height"] + 0.5, f"{what} needs scrolling at 1280x720: {box}"
    assert box["hit"], f"{what} is covered by another element"


def _hash(page) -> str:
    return page.locator("[data-outcome] [data-hash]").inner_text().strip()


def test_serve_waits_for_the_page_then_shows_everything_a_newcomer_needs(browser, tmp_path):
    with served(str(SCENARIO), "--seed", "1", "--set", "run.stop_at_consensus=false") as server:
        time.sleep(1.5)  # a run that played from server start would be hundreds of steps on by now
        assert not any("connected" in line for line in server.stderr)
        with opened(browser, server.url) as page:
            wait_until(lambda: (_timestep(page) or 0) > 0, 60, "the run to start once the page connected")
            connected = [line for line in server.stderr if "a browser connected" in line]
            assert connected == ["viewer: a browser connected at timestep 0; the run starts\n"], server.stderr

            _dismiss_notices(page)
            for name in ("Play", "Pause", "Step", "Replay", "Next seed"):
                _visible_uncovered(page, f"the {name} button", button=name)
            _visible_uncovered(page, "the readout", css="[data-readout]")
            _visible_uncovered(page, "the steps-per-frame slider", text="Steps / frame")
            _visible_uncovered(page, "the Full speed box", text="Full speed")
            _visible_uncovered(page, "the q_c colour bar (the default layer)", css='[data-legend="layer-quality"]')
            _visible_uncovered(page, "the robot-marker legend", css='[data-legend="markers"]')
            quality = page.locator('[data-legend="layer-quality"]').inner_text()
            assert "0.5" in quality and "probability" in quality
            page.get_by_text("Full speed", exact=True).hover()  # its tooltip used to cover Step
            _visible_uncovered(page, "Step, with Full speed hovered", button="Step")

            page.get_by_role("tab", name="View").click()  # the features: one click away
            page.get_by_label("Layer").click()
            page.get_by_role("option", name="features", exact=True).click()
            features = page.locator('[data-legend="layer-features"]')
            features.wait_for(timeout=20_000)
            _visible_uncovered(page, "the features legend", css='[data-legend="layer-features"]')
            assert "feature 0" in features.inner_text()

            page.get_by_role("button", name="Pause", exact=True).click()
            before = None

            def settled():
                nonlocal before
                now = _timestep(page)
                stable = now is not None and now == before
                before = now
                return stable

            wait_until(settled, 20, "the timestep to stop changing after Pause", interval=0.6)
            t0 = before
            page.get_by_role("button", name="Step", exact=True).click()
            wait_until(lambda: _timestep(page) != t0, 20, "the timestep to change after Step")
            time.sleep(1.0)
            assert _timestep(page) == t0 + 1, "Step must advance the paused run by exactly one timestep"
            canvas = page.locator("canvas").first.screenshot(path=str(tmp_path / "canvas.png"))
            variance, colours = _pixel_stats(canvas)
            assert variance > 200 and colours > 50, f"the canvas looks blank (variance {variance:.0f}, {colours} colours)"


def test_the_camera_stays_top_down_and_replay_gives_the_same_hash(browser):
    from swarmsim import load_scenario
    from swarmsim.viewer.camera import is_top_down
    from swarmsim.viewer.server import ViewerApp

    scenario = load_scenario(SCENARIO, ["run.max_steps=150", "run.stop_at_consensus=false"])
    with ViewerApp(scenario, seed=4, port=free_port(), scenario_source=str(SCENARIO)) as app, \
            opened(browser, app.url) as page:
        def camera():
            clients = list(app.server.get_clients().values())
            return clients[0].camera if len(clients) == 1 else None

        def settled_top_down():
            cam = camera()
            if cam is None:
                return None
            first = (tuple(cam.look_at), tuple(cam.position), tuple(cam.wxyz))
            time.sleep(0.4)
            return is_top_down(cam.wxyz) and first == (tuple(cam.look_at), tuple(cam.position), tuple(cam.wxyz))

        wait_until(settled_top_down, 30, "the first view")
        start = np.array(camera().look_at)
        box = page.locator("canvas").first.bounding_box()
        x, y = box["x"] + box["width"] * 0.3, box["y"] + box["height"] * 0.5
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 220, y + 120, steps=12)
        page.mouse.up()
        wait_until(settled_top_down, 30, "the camera to settle top-down after a drag")
        assert np.linalg.norm(np.array(camera().look_at) - start) > 1.0, "a drag pans the view"
        page.keyboard.down("ArrowLeft")  # viser's keyboard orbit
        time.sleep(0.6)
        page.keyboard.up("ArrowLeft")
        page.keyboard.down("ArrowUp")
        time.sleep(0.6)
        page.keyboard.up("ArrowUp")
        wait_until(settled_top_down, 30, "the camera to be put back top-down after the arrow keys")
        page.get_by_role("tab", name="View").click()
        page.get_by_role("button", name="Reset view").click()
        full = app.scene.full_view(camera().aspect)
        wait_until(lambda: np.allclose(camera().look_at, full.look_at, atol=1e-3)
              and np.allclose(camera().position, full.position, atol=1e-3), 30, "Reset view")

        wait_until(lambda: page.locator("[data-outcome]").count() and app.session.sim.done, 90, "the run to finish")
        first = wait_until(lambda: _hash(page), 30, "the hash")
        assert first == app.session.sim.trajectory_hash[:16]
        page.get_by_role("button", name="Replay", exact=True).click()
        wait_until(lambda: app.session.current.generation == 1 and app.session.sim.done, 90, "the replay to finish")
        wait_until(lambda: page.locator("[data-readout]").inner_text().count("150 of 150"), 30, "the replay's end")
        assert _hash(page) == first, "Replay must give the same trajectory hash"
        page.get_by_role("button", name="Next seed", exact=True).click()
        wait_until(lambda: app.session.current.generation == 2 and app.session.sim.done, 90, "the next seed to finish")
        wait_until(lambda: "seed 5" in page.locator("[data-readout]").inner_text() and page.locator("[data-outcome]").count(),
              30, "the next seed's outcome")
        assert wait_until(lambda: _hash(page) if _hash(page) != first else None, 30, "a new hash") != first


def test_from_a_results_row_ends_with_that_rows_hash(browser, tmp_path):
    out = tmp_path / "batch"
    made = subprocess.run(swarmsim_command("batch", str(SCENARIO), "--replicates", "2", "--workers", "1", "--seed", "9",
                                           "--set", "swarm.count=12", "--set", "run.max_steps=80", "--out", str(out),
                                           "--no-progress"), capture_output=True, text=True, timeout=300, cwd=REPO)
    assert made.returncode == 0, made.stderr
    with open(out / "results.csv", newline="") as fh:
        row = list(csv.DictReader(fh))[1]
    with served("--from", str(out), "--row", "1") as server, opened(browser, server.url) as page:
        outcome = page.locator("[data-outcome]")
        outcome.wait_for(timeout=90_000)
        assert _hash(page) == row["trajectory_hash"][:16]
        assert f"same trajectory hash as row 1 of {out}" in outcome.inner_text()
        assert "seed 9, replicate 1" in page.locator("[data-readout]").inner_text()
