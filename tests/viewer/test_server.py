"""Server tests of the viewer: ports, hosts, share handler, robustness, shared state, same run.

In-process viewers (:class:`viewer.server.ViewerApp`) are watched by headless
websocket clients (:class:`viewer.probe.Probe`) that speak viser's wire protocol,
so that malformed values and dropped connections can be sent on purpose.
"""

import inspect
import json
import math
import queue
import signal
import socket
import subprocess
import threading
import time

import pytest
from viewer_helpers import REPO, SCENARIO, free_port, serve_command, swarmsim_command

from swarmsim import load_scenario, make_simulation
from swarmsim.errors import UsageError
from viewer.probe import Probe
from viewer.runner import CommandError, RunLoop, parse_bool, parse_choice, parse_int
from viewer.server import _single_threaded_blas


def _advances(app, within: float = 20.0) -> bool:
    start = app.loop.sim.t
    end = time.monotonic() + within
    while time.monotonic() < end:
        if app.loop.sim.t > start:
            return True
        time.sleep(0.05)
    return False


def _stable_timestep(probe: Probe, app, timeout: float = 20.0) -> int:
    """Wait until the run is paused and the probe shows the loop's timestep; return it."""
    assert probe.wait_for(lambda: not app.loop.settings.playing and probe.timestep() == app.loop.sim.t, timeout)
    return probe.timestep()


# -- host and port ------------------------------------------------------------------------------


def test_default_host_is_loopback(app):
    from swarmsim.cli import build_parser
    from viewer.server import ViewerApp, serve

    args = build_parser().parse_args(["serve", str(SCENARIO)])
    assert args.host == "127.0.0.1" and args.port == 8080 and args.share is False
    assert inspect.signature(serve).parameters["host"].default == "127.0.0.1"
    assert inspect.signature(ViewerApp).parameters["host"].default == "127.0.0.1"
    assert app.server.get_host() == "127.0.0.1"
    assert app.url == f"http://127.0.0.1:{app.port}/"
    # Not reachable through another address of this machine, if it has one.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
            other = s.getsockname()[0]
        except OSError:
            other = None
    if other and not other.startswith("127."):
        with socket.socket() as c, pytest.raises(OSError):
            c.settimeout(2.0)
            c.connect((other, app.port))


def test_is_loopback():
    from viewer.server import is_loopback, url_of

    assert all(map(is_loopback, ["127.0.0.1", "127.1.2.3", "::1", "localhost", "[::1]"]))
    assert not any(map(is_loopback, ["0.0.0.0", "::", "192.168.1.4", "example.org"]))
    assert url_of("::1", 80) == "http://[::1]:80/"


def test_busy_port_is_one_line_and_exit_2():
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        proc = subprocess.run(serve_command(str(SCENARIO), "--port", str(port)), capture_output=True,
                              text=True, timeout=60, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(port) in lines[0] and "in use" in lines[0]
    assert "http://" not in proc.stdout


def test_viser_moving_to_another_port_is_an_error(scenario, monkeypatch):
    import viewer.server as server_module

    monkeypatch.setattr(server_module, "check_port_free", lambda host, port: None)
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(UsageError, match=f"port {port}.*in use"):
            server_module.ViewerApp(scenario, port=port)


def test_non_loopback_host_warns_and_ctrl_c_shuts_down_cleanly():
    port = free_port()
    proc = subprocess.Popen(serve_command(str(SCENARIO), "--host", "0.0.0.0", "--port", str(port), "--seed", "3"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    try:
        url = None
        end = time.monotonic() + 60
        while url is None and time.monotonic() < end:
            try:
                line = lines.get(timeout=1.0)
            except queue.Empty:
                assert proc.poll() is None, proc.stderr.read()
                continue
            if line.startswith("swarmsim viewer: "):
                url = line.split()[2]
        assert url == f"http://0.0.0.0:{port}/"
        with Probe("127.0.0.1", port) as probe:
            assert probe.wait_for(lambda: probe.timestep() is not None)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert code == 0, err[-2000:]
    assert "warning: serving on 0.0.0.0" in err
    assert "Traceback" not in err
    assert "viewer stopped" in err


# -- share button and share-URL handler ---------------------------------------------------------------


def test_share_disabled_by_default(app):
    from viser import _messages

    assert app.share_disabled
    with Probe("127.0.0.1", app.port) as probe:
        assert probe.wait_for(lambda: "ThemeConfigurationMessage" in probe.last)
        assert probe.last["ThemeConfigurationMessage"]["show_share_button"] is False
        probe.send(_messages.ShareUrlRequest())
        assert probe.wait_for(lambda: app.server.swarmsim_share_requests_ignored["count"] == 1, 10)
    assert app.server._share_tunnel is None  # no tunnel to share.viser.studio was opened


def test_share_flag_keeps_the_share_button(scenario):
    from viser import _messages

    from viewer.server import ViewerApp

    with ViewerApp(scenario, port=free_port(), share=True, playing=False) as app:
        assert not app.share_disabled
        handlers = app.server._websock_server._incoming_handlers[_messages.ShareUrlRequest]
        assert handlers and not hasattr(app.server, "swarmsim_share_requests_ignored")
        with Probe("127.0.0.1", app.port) as probe:
            assert probe.wait_for(lambda: "ThemeConfigurationMessage" in probe.last)
            assert probe.last["ThemeConfigurationMessage"]["show_share_button"] is True


# -- robustness ---------------------------------------------------------------------------------------


def test_malformed_gui_values_do_not_stop_the_run(app):
    from viser import _messages

    with Probe("127.0.0.1", app.port) as bad, Probe("127.0.0.1", app.port) as watcher:
        assert bad.wait_for(lambda: bad.timestep() is not None and "Robot" in bad.uuid_by_label)
        before = app.loop.rejected
        bad.set_value("Robot", 10_000)  # out of range
        bad.set_value("Layer", "<script>")  # not an option
        bad.set_value("Steps / frame", float("nan"))  # viser cannot cast it to int
        bad.set_value("Steps / frame", "fast")  # nor this
        bad.set_value("Seed", -5)  # out of range
        bad.set_value("Full speed", "yes")  # viser casts it to True: a valid (if odd) request
        bad.send(_messages.GuiUpdateMessage(bad.uuid_by_label["Robot"], {"no_such_prop": 1}))
        bad.send(_messages.GuiUpdateMessage("no-such-uuid", {"value": 1}))
        assert bad.wait_for(lambda: app.loop.rejected >= before + 3, 10)
        assert "ignored" in app.loop.status
        # Every client is shown the valid setting again.
        assert watcher.wait_for(lambda: watcher.value("Robot") == app.loop.settings.robot == 0, 10)
        assert watcher.wait_for(lambda: watcher.value("Layer") == "features", 10)
        bad.send_raw(b"\x00not a viser message")  # the server drops this connection only
        assert bad.closed.wait(10)
        assert app.thread.is_alive()
        assert _advances(app)
        assert watcher.wait_for(lambda: watcher.timestep() is not None and watcher.timestep() > 0)
    assert app.loop.settings.steps_per_frame == 2
    assert app.loop.render_errors == 0


def test_client_disconnecting_mid_frame_does_not_disturb_the_run(app):
    with Probe("127.0.0.1", app.port) as controller:
        assert controller.wait_for(lambda: "Full speed" in controller.uuid_by_label)
        controller.set_value("Full speed", True)
        assert controller.wait_for(lambda: app.loop.settings.full_speed, 10)
        for _ in range(4):
            dying = Probe("127.0.0.1", app.port)
            windows = dying.windows
            assert dying.wait_for(lambda d=dying, w=windows: d.windows > w + 2, 10)  # frames are streaming
            dying.abort()  # TCP reset in the middle of the stream
        t = app.loop.sim.t
        assert _advances(app)
        assert app.thread.is_alive() and app.loop.render_errors == 0
        assert controller.wait_for(lambda: controller.timestep() > t, 20)
    with Probe("127.0.0.1", app.port) as late:  # a new browser still gets the whole scene
        assert late.wait_for(lambda: late.timestep() is not None and late.messages.get("ImageMessage", 0) >= 2)


def test_two_clients_see_the_same_state(app):
    with Probe("127.0.0.1", app.port) as a, Probe("127.0.0.1", app.port) as b:
        assert a.wait_for(lambda: "Pause" in a.uuid_by_label and b.timestep() is not None)
        a.click("Pause")
        t = _stable_timestep(a, app)
        assert b.wait_for(lambda: b.timestep() == t)
        b.click("Step")
        assert a.wait_for(lambda: a.timestep() == t + 1) and b.wait_for(lambda: b.timestep() == t + 1)
        time.sleep(0.5)
        assert a.timestep() == b.timestep() == app.loop.sim.t == t + 1
        a.set_value("Robot", 3)
        assert b.wait_for(lambda: b.value("Robot") == 3 and b.find_markdown(r"robot 3: state [ED]"))
        assert a.find_markdown(r"robot 3: state [ED]")
        b.set_value("Layer", "selected robot's GP mean")
        assert a.wait_for(lambda: a.value("Layer") == "selected robot's GP mean")
        assert b.wait_for(lambda: app.loop.settings.layer == "gp_mean")


# -- the run itself --------------------------------------------------------------------------------


def test_watched_run_is_the_cli_run(scenario):
    """The viewer's loop, driven headless with display commands in between, makes `swarmsim run`'s run."""
    steps, seed = 90, 4  # the scenario's caco planner reads the GP maps every step (BLAS at work)
    sc = load_scenario(SCENARIO, [f"run.max_steps={steps}", "run.stop_at_consensus=false"])
    loop = RunLoop(sc, seed, fps=math.inf, steps_per_frame=7, gallery_fraction=0.25, layer_fraction=0.5)
    blas = _single_threaded_blas()  # as ViewerApp does; `swarmsim run` below keeps the default BLAS threads
    script = {2: [("layer", "gp_mean"), ("select", 5)], 4: [("pause", None), ("step", None), ("step", None)],
              5: [("play", None), ("layer", "gp_std"), ("links", False)], 7: [("full_speed", True)],
              8: [("full_speed", False), ("speed", 3), ("select", "oops"), ("layer", "quality")]}
    try:
        for tick in range(1000):
            for command, value in script.get(tick, []):
                loop.submit(command, value)
            loop.tick()
            if loop.sim.done:
                break
    finally:
        if blas is not None:
            blas.restore_original_limits()
    assert loop.sim.t == steps and loop.frames > 5 and loop.rejected == 1
    assert (loop._tile_t >= 0).any()  # gallery maps were read in between steps

    reference = make_simulation(sc, seed=seed)
    for _ in range(steps):
        reference.step()
    assert loop.sim.trajectory_hash == reference.trajectory_hash

    cli = subprocess.run(swarmsim_command("run", str(SCENARIO), "--seed", str(seed), "--set", f"run.max_steps={steps}",
                          "--set", "run.stop_at_consensus=false", "--json"),
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["trajectory_hash"] == loop.sim.trajectory_hash


def test_reset_same_seed_new_seed_strategy_and_movement(scenario):
    loop = RunLoop(scenario, 9, fps=math.inf, steps_per_frame=5, gallery_fraction=0.05)
    fresh = make_simulation(scenario, seed=9)
    first_hash = fresh.trajectory_hash
    for _ in range(3):
        loop.tick()
    assert loop.sim.t == 15
    loop.submit("reset")
    loop.tick()
    assert loop.generation == 1 and loop.sim.seed == 9
    loop.submit("pause")
    loop.submit("reset")
    loop.tick()
    assert loop.sim.t == 0 and loop.sim.trajectory_hash == first_hash and not loop.settings.playing
    loop.submit("strategy", "mfdm")
    loop.submit("movement", "cag")
    loop.submit("strategy", "nonsense")
    loop.submit("seed", 21)
    loop.submit("reset")
    loop.tick()
    assert loop.rejected == 1
    assert (loop.sim.scenario.decision.strategy, loop.sim.scenario.planner.movement) == ("mfdm", "cag")
    assert loop.sim.seed == 21 and loop.base_scenario.decision.strategy == scenario.decision.strategy
    loop.submit("new_seed")
    frame = loop.tick()
    assert frame is not None and frame.reset and frame.sync_gui
    assert loop.settings.seed == loop.sim.seed == frame.run_seed


def test_simulation_clock_ignores_wall_time(scenario):
    """Steps per frame are steps per frame, however slow or fast the wall clock runs."""
    frozen = RunLoop(scenario, 1, fps=30, steps_per_frame=4, clock=lambda: 0.0, gallery_fraction=0.01)
    for _ in range(3):
        frozen.tick()
    assert frozen.sim.t == 12
    ticks = iter(range(10**6))
    racing = RunLoop(scenario, 1, fps=30, steps_per_frame=4, clock=lambda: next(ticks) * 1000.0)
    for _ in range(3):
        racing.tick()
    assert racing.sim.t == 12 and racing.sim.trajectory_hash == frozen.sim.trajectory_hash


def test_finished_run_pauses_and_step_stays_put(scenario):
    sc = load_scenario(SCENARIO, ["run.max_steps=6"])
    loop = RunLoop(sc, 2, fps=math.inf, steps_per_frame=4, gallery_fraction=0.01)
    loop.tick()
    loop.tick()
    assert loop.sim.t == 6 and loop.sim.done and not loop.settings.playing
    assert loop.status.startswith("run finished")
    loop.submit("step")
    loop.submit("play")
    loop.tick()
    assert loop.sim.t == 6 and not loop.settings.playing


def test_command_parsers():
    assert parse_int("12", 0, 20, "x") == 12 and parse_int(3.0, 0, 5, "x") == 3
    for bad in (True, 2.5, float("nan"), "ten", None, [1], 99):
        with pytest.raises(CommandError):
            parse_int(bad, 0, 20, "x")
    assert parse_bool(False, "x") is False
    with pytest.raises(CommandError):
        parse_bool("false", "x")
    assert parse_choice("b", ["a", "b"], "x") == "b"
    assert parse_choice("Bee", ["a", "b"], "x", {"a": "Ay", "b": "Bee"}) == "b"
    with pytest.raises(CommandError):
        parse_choice("c", ["a", "b"], "x")
    loop = RunLoop(load_scenario(SCENARIO), 0, fps=math.inf, playing=False)
    loop.submit("launch_missiles", 1)
    loop.tick()
    assert loop.rejected == 1 and "unknown command" in loop.status
