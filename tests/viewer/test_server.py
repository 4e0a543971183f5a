"""Server tests of the viewer: ports, hosts, share handler, waiting for a browser, the flat camera,
notes beside controls, robustness, shared state.

In-process viewers (:class:`swarmsim.viewer.server.ViewerApp`) are watched by headless
websocket clients (:class:`swarmsim.viewer.probe.Probe`) that speak viser's wire protocol,
so that malformed values and dropped connections can be sent on purpose.
"""

import inspect
import math
import queue
import signal
import socket
import subprocess
import threading
import time

import pytest
from viewer_helpers import REPO, SCENARIO, free_port, serve_command, sigint_as_default

from swarmsim.errors import UsageError
from swarmsim.viewer.camera import is_top_down
from swarmsim.viewer.probe import Probe


def _advances(app, within: float = 20.0) -> bool:
    start = app.session.sim.t
    end = time.monotonic() + within
    while time.monotonic() < end:
        if app.session.sim.t > start:
            return True
        time.sleep(0.05)
    return False


def _stable_timestep(probe: Probe, app, timeout: float = 20.0) -> int:
    """Wait until the run is paused and the probe shows the loop's timestep; return it."""
    assert probe.wait_for(lambda: not app.session.settings.playing and probe.timestep() == app.session.sim.t, timeout)
    return probe.timestep()


# -- host and port ------------------------------------------------------------------------------


def test_default_host_is_loopback(app):
    from swarmsim.cli import build_parser
    from swarmsim.viewer.server import ViewerApp, serve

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
    from swarmsim.viewer.server import is_loopback, url_of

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


def test_a_swarm_too_big_to_watch_is_one_line_and_exit_2():
    from swarmsim.viewer.runspec import MAX_ROBOTS

    sets = ("--set", "arena.size=128", "--set", f"swarm.count={MAX_ROBOTS + 1}")  # valid for `swarmsim run`
    proc = subprocess.run(serve_command(str(SCENARIO), *sets, "--port", str(free_port())), capture_output=True,
                          text=True, timeout=60, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"swarm.count: {MAX_ROBOTS + 1} robots are more than the viewer draws and runs" in lines[0]
    assert "http://" not in proc.stdout


def _ctrl_c_once_streaming(proc, port: int) -> int:
    """Wait until the served run streams a timestep, press Ctrl-C; the exit code."""
    with Probe("127.0.0.1", port) as probe:
        assert probe.wait_for(lambda: probe.timestep() is not None)
    proc.send_signal(signal.SIGINT)
    return proc.wait(timeout=60)  # a loaded machine takes a while; this checks the exit, not its speed


def test_viser_moving_to_another_port_is_an_error(scenario, monkeypatch):
    import swarmsim.viewer.server as server_module

    monkeypatch.setattr(server_module, "check_port_free", lambda host, port: None)
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(UsageError, match=f"port {port}.*in use"):
            server_module.ViewerApp(scenario, port=port)


def test_non_loopback_host_warns_and_ctrl_c_shuts_down_cleanly():
    port = free_port()
    proc = subprocess.Popen(preexec_fn=sigint_as_default, args=serve_command(str(SCENARIO), "--host", "0.0.0.0", "--port", str(port), "--seed", "3"),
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
        code = _ctrl_c_once_streaming(proc, port)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert code == 0, err[-2000:]
    assert "warning: serving on 0.0.0.0" in err
    assert "Traceback" not in err
    assert "viewer stopped" in err


def test_serve_a_shipped_scenario_by_name_from_any_folder(tmp_path):
    port = free_port()
    proc = subprocess.Popen(preexec_fn=sigint_as_default, args=serve_command("distributed", "--port", str(port), "--seed", "3"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        url = next((line.split()[2] for line in proc.stdout if line.startswith("swarmsim viewer: ")), None)
        assert url == f"http://127.0.0.1:{port}/", proc.stderr.read()
        code = _ctrl_c_once_streaming(proc, port)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert code == 0 and "Traceback" not in err, err[-2000:]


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

    from swarmsim.viewer.server import ViewerApp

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
        before = app.session.stats.rejected
        bad.set_value("Robot", 10_000)  # out of range
        bad.set_value("Layer", "<script>")  # not an option
        bad.set_value("Steps / frame", float("nan"))  # viser cannot cast it to int
        bad.set_value("Steps / frame", "fast")  # nor this
        bad.set_value("Seed", -5)  # out of range
        bad.set_value("Full speed", "yes")  # viser casts it to True: a valid (if odd) request
        bad.send(_messages.GuiUpdateMessage(bad.uuid_by_label["Robot"], {"no_such_prop": 1}))
        bad.send(_messages.GuiUpdateMessage("no-such-uuid", {"value": 1}))
        assert bad.wait_for(lambda: app.session.stats.rejected >= before + 3, 10)
        assert watcher.wait_for(lambda: watcher.find_text("robot 10000 is outside 0..35"), 10)  # beside Robot
        # Every client is shown the valid setting again.
        assert watcher.wait_for(lambda: watcher.value("Robot") == app.session.settings.robot == 0, 10)
        assert watcher.wait_for(lambda: watcher.value("Layer") == "true comm. quality", 10)  # the default
        bad.send_raw(b"\x00not a viser message")  # the server drops this connection only
        assert bad.closed.wait(10)
        assert app.thread.is_alive()
        assert _advances(app)
        assert watcher.wait_for(lambda: watcher.timestep() is not None and watcher.timestep() > 0)
    assert app.session.settings.steps_per_frame == 2
    assert app.session.stats.render_errors == 0


def test_client_disconnecting_mid_frame_does_not_disturb_the_run(app):
    with Probe("127.0.0.1", app.port) as controller:
        assert controller.wait_for(lambda: "Full speed" in controller.uuid_by_label)
        controller.set_value("Full speed", True)
        assert controller.wait_for(lambda: app.session.settings.full_speed, 10)
        for _ in range(4):
            dying = Probe("127.0.0.1", app.port)
            windows = dying.windows
            assert dying.wait_for(lambda d=dying, w=windows: d.windows > w + 2, 10)  # frames are streaming
            dying.abort()  # TCP reset in the middle of the stream
        t = app.session.sim.t
        assert _advances(app)
        assert app.thread.is_alive() and app.session.stats.render_errors == 0
        assert controller.wait_for(lambda: controller.timestep() > t, 20)
    with Probe("127.0.0.1", app.port) as late:  # a new browser still gets the whole scene
        assert late.wait_for(lambda: late.timestep() is not None and late.messages.get("ImageMessage", 0) >= 2)


def test_two_clients_see_the_same_state(app):
    with Probe("127.0.0.1", app.port) as a, Probe("127.0.0.1", app.port) as b:
        assert a.wait_for(lambda: "Run" in a.uuid_by_label and b.timestep() is not None)
        a.click("Run", "Pause")
        t = _stable_timestep(a, app)
        assert b.wait_for(lambda: b.timestep() == t)
        b.click("Run", "Step")
        assert a.wait_for(lambda: a.timestep() == t + 1) and b.wait_for(lambda: b.timestep() == t + 1)
        time.sleep(0.5)
        assert a.timestep() == b.timestep() == app.session.sim.t == t + 1
        a.set_value("Robot", 3)
        assert b.wait_for(lambda: b.value("Robot") == 3 and b.find_text(r"robot 3: state [ED]"))
        assert a.wait_for(lambda: a.find_text(r"robot 3: state [ED]"))  # the other client's frame may come later
        b.set_value("Layer", "selected robot's GP mean")
        assert a.wait_for(lambda: a.value("Layer") == "selected robot's GP mean")
        assert b.wait_for(lambda: app.session.settings.layer == "gp_mean")
        assert a.wait_for(lambda: a.find_text(r"Arena: robot 3's GP mean"))  # the legend follows the layer


# -- waiting for a browser, the flat camera, notes ---------------------------------------------------


def test_the_run_waits_for_the_first_browser(scenario):
    from swarmsim.viewer.server import ViewerApp

    with ViewerApp(scenario, seed=2, port=free_port()) as app:
        frames = app.session.stats.frames
        app.session.submit("layer", "features")  # the session thread is alive and makes frames...
        assert _wait(lambda: app.session.stats.frames > frames and app.session.settings.layer == "features")
        assert app.session.sim.t == 0 and app.session.stats.steps == 0  # ...but does not step
        with Probe("127.0.0.1", app.port) as probe:
            assert probe.wait_for(lambda: probe.timestep() is not None and probe.timestep() > 0)
        assert not app.session.waiting


def _wait(predicate, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _server_camera(app):
    """The server's view of its one client's camera (None until the client is registered)."""
    clients = list(app.server.get_clients().values())
    return clients[0].camera if len(clients) == 1 else None


def _first_view(app) -> bool:
    """The client got its first view (the lock answers a browser's first camera report with it)."""
    camera = _server_camera(app)
    return camera is not None and _close(camera.look_at, app.scene.full_view(4 / 3).look_at)


def test_a_tilted_or_turned_camera_is_put_back_top_down(app):
    def sent() -> int:
        return sum(probe.messages.get(f"SetCamera{k}Message", 0) for k in ("Position", "LookAt", "UpDirection"))

    with Probe("127.0.0.1", app.port) as probe:
        assert probe.wait_for(lambda: probe.timestep() is not None)
        assert _wait(lambda: _first_view(app))
        for position, up in (((40.0, -20.0, 60.0), (0.0, 1.0, 0.0)),  # an orbit: tilted
                             ((30.0, 30.0, 90.0), (1.0, 0.0, 0.0))):  # turned about the vertical
            before = sent()
            probe.send_camera(position, (30.0, 30.0, 0.0), up)
            assert probe.wait_for(lambda b=before: sent() > b)  # the server answered with a camera pose
            camera = _server_camera(app)  # the pose it sent (the probe does not move on its own)
            distance = math.dist(position, (30.0, 30.0, 0.0))
            assert _wait(lambda c=camera, d=distance: is_top_down(c.wxyz) and _close(c.look_at, (30.0, 30.0, 0.0))
                         and _close(c.position, (30.0, 30.0, d)))


def _close(a, b, tol=1e-6) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b, strict=True))


def test_reset_view_frames_the_whole_scene(app):
    with Probe("127.0.0.1", app.port) as probe:
        assert probe.wait_for(lambda: "Reset view" in probe.uuid_by_label) and _wait(lambda: _first_view(app))
        probe.send_camera((5.0, 5.0, 12.0), (5.0, 5.0, 0.0))  # zoomed into a corner
        assert _wait(lambda: _close(_server_camera(app).look_at, (5.0, 5.0, 0.0)))
        probe.click("Reset view")
        full = app.scene.full_view(4 / 3)
        assert probe.wait_for(lambda: _close(probe.last["SetCameraLookAtMessage"]["look_at"], full.look_at)
                              and _close(probe.last["SetCameraPositionMessage"]["position"], full.position))


def test_a_browser_whose_canvas_changes_shape_is_framed_again_for_it(app):
    """The guarantee behind every window size: framing follows the canvas the browser reports."""
    with Probe("127.0.0.1", app.port) as probe:
        assert probe.wait_for(lambda: probe.timestep() is not None) and _wait(lambda: _first_view(app))
        probe.send_camera((5.0, 5.0, 12.0), (5.0, 5.0, 0.0))  # zoomed into a corner, same canvas
        assert _wait(lambda: _close(_server_camera(app).look_at, (5.0, 5.0, 0.0)))
        probe.send_camera((5.0, 5.0, 12.0), (5.0, 5.0, 0.0), aspect=4 / 3 * 1.004)  # the canvas's pixels rounded
        time.sleep(0.5)
        assert _close(_server_camera(app).position, (5.0, 5.0, 12.0)), "a rounding is not a new canvas"
        for aspect in (0.55, 1.9):  # a narrow window, then a wide one
            probe.send_camera((5.0, 5.0, 12.0), (5.0, 5.0, 0.0), aspect=aspect)
            full = app.scene.full_view(int(600 * aspect) / 600)
            assert probe.wait_for(lambda f=full: _close(probe.last["SetCameraPositionMessage"]["position"], f.position))
