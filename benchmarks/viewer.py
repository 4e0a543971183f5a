"""Viewer benchmark: simulation speed watched at full speed vs headless, and frames streamed.

    python benchmarks/viewer.py [--scenario scenarios/continuous.yaml] [--seconds 10]
                                [--clients 1] [--browser] [--set KEY=VALUE ...] [--json]
                                [--robots N] [--pace full|default]
    python benchmarks/viewer.py --robots 36,150,1000 --pace default    # one line per swarm size

``--robots N`` sets ``swarm.count=N`` and the arena side that keeps the paper's density
(``64 sqrt(N / 36)``); several sizes, comma-separated, are measured one after the other.
``--pace default`` watches at the viewer's default steps per frame instead of full speed.

Phases on the same scenario and seed, each ``--seconds`` long:

1. headless: ``Simulation.step`` in a loop, with BLAS limited to one thread as
   ``swarmsim run`` and the viewer do, then with the default BLAS threads (for the record);
2. watched: an in-process viewer (:class:`swarmsim.viewer.server.ViewerApp`) at full speed with
   ``--clients`` headless websocket clients (:class:`swarmsim.viewer.probe.Probe`, each in its own
   process, decoding every window like a browser) or, with ``--browser``, one headless Chromium page;
3. headless again (one BLAS thread), to bracket the machine's load.

Reported: steps per second in each phase and the watched/headless ratio; frames per
second rendered by the server and windows per second received by each client; the
share of wall time the loop thread spent stepping, rendering and on GP textures.
The run never stops at consensus here (``run.stop_at_consensus=false``), so every
phase steps the same kind of run. The machine's load average (1 minute) is printed before
and after: on a shared machine the figures mean little without it.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from common import paper_density_side  # noqa: E402  (benchmarks/, the script's own folder)

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rate(times: list[float]) -> float:
    """Events per second between the first and the last of ``times``."""
    return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0


def headless(scenario, seed: int, seconds: float, blas_threads: int | None = None) -> float:
    """Steps per second of a bare simulation (optionally with BLAS limited, as the viewer does)."""
    from contextlib import nullcontext

    from swarmsim import make_simulation

    limit = nullcontext()
    if blas_threads is not None:
        from threadpoolctl import threadpool_limits

        limit = threadpool_limits(limits=blas_threads)
    with limit:
        sim = make_simulation(scenario, seed=seed)
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            sim.step()
        return sim.t / (time.perf_counter() - start)


def watched(scenario, seed: int, seconds: float, clients: int, browser: bool, gallery: bool = True,
            full_speed: bool = True) -> dict:
    """Run the viewer (at full speed, or at its default pace) with clients attached; measure it."""
    from swarmsim.viewer.server import ViewerApp

    port = free_port()
    app = ViewerApp(scenario, seed, port=port, full_speed=full_speed, playing=False, wait_for_browser=False)
    probes, page, pw, chromium = [], None, None, None
    try:
        if browser:
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            chromium = pw.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
            page = chromium.new_page(viewport={"width": 1280, "height": 720})
            page.goto(app.url)
            page.wait_for_selector("canvas", state="attached", timeout=60_000)
            time.sleep(3.0)
        # Each client is its own process, like a browser: its decoding does not share our GIL.
        start_at = time.time() + 6.0
        probes = [subprocess.Popen([sys.executable, __file__, "--probe-child", str(port), str(start_at), str(seconds)],
                                   stdout=subprocess.PIPE, text=True) for _ in range(clients)]
        session, stats = app.session, app.session.stats
        frame_times: list[float] = []
        display = session.renderer
        display_render = display.render

        def timed_render(frame):
            frame_times.append(time.perf_counter())
            return display_render(frame)

        display.render = timed_render
        if not gallery:
            session.submit("gallery", False)
        session.submit("play")
        time.sleep(max(0.0, start_at - time.time()))  # warm up: first tiles, first frames
        s0, st0, rt0 = stats.steps, stats.step_time, stats.render_time
        g0, p0 = session.textures.spent_total, session.textures.tile_predictions
        start = time.perf_counter()
        time.sleep(seconds)
        dt = time.perf_counter() - start
        seen = [json.loads(p.communicate(timeout=180)[0]) for p in probes]
        result = {
            "steps_per_s": (stats.steps - s0) / dt,
            "frames_per_s": _rate([t for t in frame_times if start <= t <= start + dt]),
            "client_windows_per_s": [c["windows_per_s"] for c in seen],
            "client_kbytes_per_s": [c["kbytes_per_s"] for c in seen],
            "share_stepping": (stats.step_time - st0) / dt,
            "share_rendering": (stats.render_time - rt0) / dt,
            "share_gp_textures": (session.textures.spent_total - g0) / dt,
            "tiles_per_s": (session.textures.tile_predictions - p0) / dt,
            "tiles_off_page": _off_page(session.textures),
            "render_errors": stats.render_errors,
            "t_end": session.sim.t,
        }
        if page is not None:
            result["browser_fps"] = page.evaluate(
                """() => new Promise(done => { let n = 0; const t0 = performance.now();
                     function f() { n++; if (performance.now() - t0 < 2000) requestAnimationFrame(f);
                                    else done(n / ((performance.now() - t0) / 1000)); }
                     requestAnimationFrame(f); })""")
        return result
    finally:
        for p in probes:
            if p.poll() is None:
                p.kill()
        if chromium is not None:
            chromium.close()
            pw.stop()
        app.close()


def _off_page(work) -> int:
    """How many robots off the gallery's page have a tile (none should: they are never predicted)."""
    made = work.tile_t >= 0
    made[work.page.start:work.page.stop] = False
    return int(made.sum())


def probe_child(port: int, start_at: float, seconds: float) -> int:
    """A websocket client process: count what it receives in [start_at, start_at + seconds]."""
    from swarmsim.viewer.probe import Probe

    with Probe("127.0.0.1", port) as probe:
        time.sleep(max(0.0, start_at - time.time()))
        w0, b0, t0 = probe.windows, probe.bytes, time.perf_counter()
        time.sleep(seconds)
        dt = time.perf_counter() - t0
        print(json.dumps({"windows_per_s": (probe.windows - w0) / dt, "kbytes_per_s": (probe.bytes - b0) / dt / 1e3}))
    return 0


def main(argv=None) -> int:
    if argv is None and len(sys.argv) == 5 and sys.argv[1] == "--probe-child":
        return probe_child(int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=str(REPO / "scenarios" / "continuous.yaml"))
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--clients", type=int, default=1, help="headless websocket clients while watched")
    parser.add_argument("--browser", action="store_true", help="also watch with one headless Chromium page")
    parser.add_argument("--no-gallery", action="store_true", help="switch the GP gallery off while watched")
    parser.add_argument("--robots", default="", help="swarm sizes at the paper's density, e.g. 36,150,1000")
    parser.add_argument("--pace", choices=("full", "default"), default="full",
                        help="watch at full speed (default) or at the viewer's default steps per frame")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    sizes = [int(n) for n in args.robots.split(",") if n.strip()] or [None]
    for robots in sizes:
        measure(args, robots)
    return 0


def measure(args, robots: int | None) -> None:
    """Measure one scenario (``robots`` robots at the paper's density, or as loaded) and report it."""
    from swarmsim import load_scenario

    sized = [f"swarm.count={robots}", f"arena.size={paper_density_side(robots)}"] if robots else []
    overrides = ["run.stop_at_consensus=false", "run.max_steps=100000000", *sized, *args.overrides]
    scenario = load_scenario(args.scenario, overrides)
    load_before = os.getloadavg()[0]
    h1 = headless(scenario, args.seed, args.seconds, blas_threads=1)
    h0 = headless(scenario, args.seed, args.seconds)
    w = watched(scenario, args.seed, args.seconds, args.clients, args.browser, not args.no_gallery,
                full_speed=args.pace == "full")
    h2 = headless(scenario, args.seed, args.seconds, blas_threads=1)
    base = (h1 + h2) / 2
    load = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    report = {
        "scenario": args.scenario, "overrides": [*sized, *args.overrides], "robots": scenario.swarm.count,
        "arena": scenario.arena.size, "pace": args.pace, "load_average_1min": load, "cores": os.cpu_count(),
        "strategy": scenario.decision.strategy, "movement": scenario.planner.movement,
        "headless_steps_per_s": [round(h1, 1), round(h2, 1)],
        "headless_default_blas_steps_per_s": round(h0, 1),
        "watched": {k: (round(v, 3) if isinstance(v, float) else [round(x, 1) for x in v] if isinstance(v, list) else v)
                    for k, v in w.items()},
        "watched_over_headless": round(w["steps_per_s"] / base, 3),
        "watched_over_headless_default_blas": round(w["steps_per_s"] / h0, 3),
    }
    if args.json:
        print(json.dumps(report), flush=True)
        return
    pace = "full speed" if args.pace == "full" else "default pace"
    print(f"scenario {args.scenario} {' '.join(report['overrides'])}: {scenario.swarm.count} robots, "
          f"arena {scenario.arena.size}, {scenario.decision.strategy}/{scenario.planner.movement}, "
          f"{args.seconds:g} s per phase; load average {load[0]:.2f} before, {load[1]:.2f} after "
          f"({os.cpu_count()} cores)")
    print(f"  headless          {h1:8.1f} steps/s (before)  {h2:8.1f} steps/s (after), 1 BLAS thread (as run/serve)")
    print(f"  headless          {h0:8.1f} steps/s with the default BLAS threads (a bare Simulation loop)")
    print(f"  watched ({pace}) {w['steps_per_s']:8.1f} steps/s = {report['watched_over_headless']:.2f} x headless "
          f"(1 BLAS thread), {report['watched_over_headless_default_blas']:.2f} x headless (default BLAS)")
    print(f"  frames            {w['frames_per_s']:8.1f} /s rendered; per client "
          + ", ".join(f"{x:.1f}" for x in w["client_windows_per_s"]) + " windows/s, "
          + ", ".join(f"{x:.0f}" for x in w["client_kbytes_per_s"]) + " kB/s")
    print(f"  gallery           {w['tiles_per_s']:8.1f} tiles/s made, {w['tiles_off_page']} off the first page")
    if "browser_fps" in w:
        print(f"  browser           {w['browser_fps']:8.1f} animation frames/s in headless Chromium (software GL)")
    print(f"  loop thread       stepping {w['share_stepping']:.0%}, rendering {w['share_rendering']:.0%}, "
          f"GP textures {w['share_gp_textures']:.0%} of wall time", flush=True)


if __name__ == "__main__":
    sys.exit(main())
