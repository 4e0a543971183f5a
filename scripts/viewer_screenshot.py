"""Make the README's screenshot of the live viewer (``docs/img/viewer.png``), on purpose only.

    python scripts/viewer_screenshot.py [--out docs/img/viewer.png] [--steps 600] [--layer quality]
                                        [--tab Plot] [--width 1280 --height 720] [--set KEY=VALUE ...]

Starts the viewer in this process on a free port, opens it in headless Chromium
(Debian's ``/usr/bin/chromium``, through Playwright) at the given window size, lets the
run reach ``--steps`` timesteps, pauses it, shows ``--layer`` and the ``--tab`` tab, and
writes the page's screenshot to ``--out``. The test suite never writes into the
working tree; run this when the viewer's look changes and commit the picture.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
LAYER_LABELS = {"features": "features", "quality": "true comm. quality", "gp_mean": "selected robot's GP mean",
                "gp_std": "selected robot's GP std"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=str(REPO / "scenarios" / "continuous.yaml"))
    parser.add_argument("--set", dest="overrides", action="append", default=["run.stop_at_consensus=false"],
                        metavar="KEY=VALUE")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps", type=int, default=600, help="timestep to pause at")
    parser.add_argument("--layer", choices=sorted(LAYER_LABELS), default="quality")
    parser.add_argument("--robot", type=int, default=3, help="the selected robot")
    parser.add_argument("--tab", choices=("Plot", "View", "Scenario"), default="Plot")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "img" / "viewer.png")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    from swarmsim import load_scenario
    from swarmsim.viewer.server import ViewerApp

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    scenario = load_scenario(args.scenario, args.overrides)
    with ViewerApp(scenario, args.seed, port=port, scenario_source=args.scenario, full_speed=True) as app, \
            sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        page = chromium.new_page(viewport={"width": args.width, "height": args.height})
        page.goto(app.url, wait_until="domcontentloaded", timeout=60_000)
        page.wait_for_selector("[data-readout]", timeout=60_000)
        session = app.session
        session.submit("select", args.robot)
        session.submit("layer", args.layer)
        while session.sim.t < args.steps and not session.sim.done:
            time.sleep(0.05)
        session.submit("pause")
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click(timeout=2000)
        page.get_by_role("tab", name=args.tab).click()
        time.sleep(3.0)  # the gallery's tiles and the browser's frames catch up
        args.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.out))
        chromium.close()
    print(f"{args.out}: timestep {session.sim.t}, {args.width}x{args.height}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
