"""``swarmsim serve``: the live viewer, a viser server watching one run.

:func:`serve` is what the command line calls. It checks the port itself before
viser starts (viser would silently move to the next free port; a busy port is a
:class:`~swarmsim.errors.UsageError` instead, and so is viser ending up on any other
port), binds loopback unless ``host`` says otherwise (and warns when it does), hides
viser's share button and unregisters its share-URL handlers unless ``share``, prints
the URL, and serves until Ctrl-C (or SIGTERM), which shuts everything down cleanly.

:class:`ViewerApp` is the same viewer as an object, for tests and benchmarks: the
viser server, the :class:`~swarmsim.viewer.session.Session` and its thread, the scene and the
panel. The run does not advance until the first browser connects (viser's
``on_client_connect``); each browser's camera is kept top-down (:mod:`swarmsim.viewer.camera`).
"""

from __future__ import annotations

import contextlib
import errno
import io
import ipaddress
import logging
import os
import socket
import sys
import threading
import time
import warnings

from swarmsim.config import Scenario
from swarmsim.errors import UsageError
from swarmsim.process import sigterm_as_interrupt
from swarmsim.viewer import camera
from swarmsim.viewer.camera import ORBIT_OFF_JS
from swarmsim.viewer.panel import Panel
from swarmsim.viewer.runspec import RunSpec, check_viewable, from_scenario, print_warnings
from swarmsim.viewer.scene import ViewerScene
from swarmsim.viewer.session import Session

LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost"}


def is_loopback(host: str) -> bool:
    """True when ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_port_free(host: str, port: int) -> None:
    """Raise :class:`UsageError` (one line) unless ``host:port`` can be bound right now.

    Binds every address ``host`` resolves to with ``SO_REUSEADDR``, as asyncio's
    server does, so a port left in TIME_WAIT counts as free and a listening one as busy.
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise UsageError(f"--host {host}: cannot resolve it ({exc.strerror})") from None
    seen = set()
    for family, kind, proto, _, address in infos:
        if (family, address) in seen:
            continue
        seen.add((family, address))
        sock = socket.socket(family, kind, proto)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise UsageError(f"port {port} on {host} is already in use; choose another with --port") from None
            if exc.errno == errno.EACCES:
                raise UsageError(f"port {port} on {host}: permission denied; choose another with --port") from None
            if exc.errno == errno.EADDRNOTAVAIL:
                raise UsageError(f"--host {host}: not an address of this machine") from None
            raise UsageError(f"cannot bind {host}:{port}: {exc.strerror or exc}") from None
        finally:
            sock.close()


def url_of(host: str, port: int) -> str:
    """The http URL of ``host:port`` (IPv6 addresses in brackets)."""
    try:
        if ipaddress.ip_address(host.strip("[]")).version == 6:
            host = f"[{host.strip('[]')}]"
    except ValueError:
        pass
    return f"http://{host}:{port}/"


def _disable_share(server) -> bool:
    """Unregister viser's share-URL request handlers; True if none is left.

    viser registers them on its websocket server whatever the theme says, so hiding
    the button alone would still let any page open a public tunnel. A request that
    arrives anyway is answered by a no-op that counts it.
    """
    from viser import _messages

    ws = server._websock_server
    handlers = getattr(ws, "_incoming_handlers", None)
    if handlers is None:  # pragma: no cover - a viser without this internal
        return False
    ignored = {"count": 0}

    def refuse(client_id, message) -> None:
        ignored["count"] += 1

    for cls in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
        handlers.pop(cls, None)
        ws.register_handler(cls, refuse)
    server.swarmsim_share_requests_ignored = ignored
    return all(handlers.get(cls) == [refuse] for cls in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect))


class _OneLine(logging.Filter):
    """Turn websockets' traceback for a connection dropped on a malformed frame into one line."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            record.msg = "viewer: dropped a browser connection: %s: %s"
            record.args = (type(exc).__name__, str(exc)[:200])
            record.exc_info = None
            record.exc_text = None
        return True


def _quiet_client_errors(server, log) -> None:
    """Report errors caused by a browser's bad message in one line instead of a traceback.

    viser handles each incoming message in its own asyncio task; a value it cannot
    cast (say, text for a number) fails that task only, and asyncio reports it through
    the loop's exception handler. The server, the other clients and the run go on.
    """
    loop = server.get_event_loop()

    def handler(_, context) -> None:
        exc = context.get("exception")
        what = f"{type(exc).__name__}: {exc}" if exc is not None else context.get("message", "?")
        log(f"viewer: ignored a malformed message from a browser ({' '.join(what.split())[:200]})")

    loop.call_soon_threadsafe(loop.set_exception_handler, handler)
    logger = logging.getLogger("websockets.server")
    if not any(isinstance(f, _OneLine) for f in logger.filters):
        logger.addFilter(_OneLine())


@contextlib.contextmanager
def _quiet_stdout(verbose: bool):
    """Swallow viser's own console output (its banner, "Server stopped") unless ``verbose``."""
    if verbose:
        yield
        return
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _ignore_late_camera_messages() -> None:
    """Silence viser's warning about camera messages queued for a browser that just left.

    The flat camera (:mod:`swarmsim.viewer.camera`) answers camera updates from viser's thread
    pool; an answer that arrives after its browser disconnected is harmless and dropped.
    """
    warnings.filterwarnings("ignore", message=r"Queued a SetCamera\w+Message on a closed connection",
                            category=UserWarning)


class Display:
    """The session's renderer: the scene and the panel, one ``server.atomic()`` group per frame."""

    def __init__(self, server, scene, panel):
        self.server, self.scene, self.panel = server, scene, panel

    def render(self, frame) -> dict:
        """Push one frame to every connected browser; returns costs (s) the session charges to budgets."""
        with self.server.atomic():
            tiles = self.scene.draw(frame)
            self.panel.draw(frame)
        return {"tiles": tiles}


def _send_orbit_off(server) -> None:
    """Queue :data:`swarmsim.viewer.camera.ORBIT_OFF_JS` for every browser, now and later (viser replays it)."""
    from viser import _messages

    server._websock_server.queue_message(_messages.RunJavascriptMessage(source=ORBIT_OFF_JS))


class ViewerApp:
    """A running viewer: viser server + session thread + scene and panel. Call :meth:`close` to stop.

    ``spec`` is a :class:`~swarmsim.viewer.runspec.RunSpec`, or a scenario (then ``seed`` and
    ``scenario_source`` make the spec). The run waits for the first browser unless
    ``wait_for_browser=False``. Extra keyword arguments go to
    :class:`~swarmsim.viewer.session.Session` (``fps``, ``steps_per_frame``, ``full_speed``,
    ``playing``, ``loop``, ...).
    """

    def __init__(self, spec: RunSpec | Scenario, seed: int | None = None, *, host: str = "127.0.0.1",
                 port: int = 8080, share: bool = False, scenario_source: str | None = None, verbose: bool = False,
                 wait_for_browser: bool = True, **session_options):
        if not isinstance(spec, RunSpec):
            spec = from_scenario(spec, scenario_source, seed=seed)
        check_viewable(spec)
        check_port_free(host, port)
        _ignore_late_camera_messages()
        self.spec = spec
        self._verbose = verbose
        self.server = None
        try:
            self.session = Session(spec, wait_for_browser=wait_for_browser,
                                   log=lambda message: print(message, file=sys.stderr, flush=True), **session_options)
            import viser  # lazily: only the viewer needs it

            with _quiet_stdout(verbose):  # viser's banner: serve() prints its own URL line
                self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
            self.host, self.port = host, int(self.server.get_port())
            if self.port != port:
                raise UsageError(f"port {port} on {host} is already in use; choose another with --port")
            _quiet_client_errors(self.server, self.session.log)
            self.server.gui.configure_theme(control_width="medium", show_logo=False,
                                            show_share_button=bool(share), dark_mode=False)
            self.server.gui.main_panel.dock_right()  # controls beside the scene, not over it
            self.share_disabled = False if share else _disable_share(self.server)
            self.server.gui.set_panel_label("swarmsim")

            sc, session = spec.scenario, self.session
            self.scene = ViewerScene(self.server, sc.arena.size, sc.swarm.count, sc.radio.range, sc.robot.radius,
                                     lambda i: session.submit("select", i))
            self.panel = Panel(self.server, session.submit, self.scene, spec)
            session.renderer = Display(self.server, self.scene, self.panel)
            _send_orbit_off(self.server)

            @self.server.on_client_connect
            async def _(client) -> None:  # async: runs before viser hands the client's first camera to callbacks
                camera.lock(client, self.scene.full_view)
                session.submit("browser")

            self._stop = threading.Event()
            self.thread = threading.Thread(target=session.run, args=(self._stop,), name="swarmsim-run", daemon=True)
            self.thread.start()
        except BaseException:
            if self.server is not None:
                self.server.stop()
            raise
        self._closed = False

    @property
    def url(self) -> str:
        """Where a browser finds the viewer."""
        return url_of(self.host, self.port)

    def wait(self) -> None:
        """Block until :meth:`close` is called from elsewhere (Ctrl-C raises KeyboardInterrupt here)."""
        while self.thread.is_alive():
            self.thread.join(0.25)

    def close(self) -> None:
        """Stop the session thread and the server (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self.session.submit("pause")  # wake the session if it waits for commands
        self.thread.join(5.0)
        with _quiet_stdout(self._verbose):
            self.server.stop()

    def __enter__(self) -> ViewerApp:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve(spec: RunSpec, host: str = "127.0.0.1", port: int = 8080, share: bool = False, loop: bool = False,
          exit_process: bool = False) -> int:
    """Serve the viewer of ``spec`` until interrupted; the exit code of ``swarmsim serve``.

    With ``exit_process`` (the command line), the process ends right after the viewer has
    stopped, without the interpreter's finalization: there, at a rate of a few percent,
    a C extension's thread aborted the process (SIGABRT, "terminate called without an
    active exception") after everything of the viewer had already been shut down.
    """
    check_viewable(spec)  # before anything is printed: a swarm too big to watch, a bad host or busy port is one line
    check_port_free(host, port)
    if not is_loopback(host):
        print(f"warning: serving on {host}: anyone who can reach this address can watch and control the run",
              file=sys.stderr, flush=True)
    print_warnings(spec)
    app = ViewerApp(spec, host=host, port=port, share=share, loop=loop)
    if share:
        print("share button enabled: a share URL makes the viewer public through share.viser.studio",
              file=sys.stderr, flush=True)
    print(f"swarmsim viewer: {app.url}  (Ctrl-C to stop)", flush=True)
    print(f"the run ({spec.source}, {spec.seed.label}) starts when a browser connects", file=sys.stderr, flush=True)
    try:
        with sigterm_as_interrupt():
            try:
                app.wait()
            except KeyboardInterrupt:
                pass
            finally:
                app.close()
    finally:
        _join_daemon_threads(timeout=5.0)
    print("viewer stopped", file=sys.stderr, flush=True)
    if exit_process:
        sys.stdout.flush()
        os._exit(0)
    return 0


def _join_daemon_threads(timeout: float) -> None:
    """Give the server's daemon threads (websocket handlers winding down) time to finish.

    A daemon thread still running while the interpreter finalizes can abort the process
    (CPython's "could not acquire lock for <stdout> at interpreter shutdown"), the likely
    cause of a rare exit status -6 after Ctrl-C. Only ``serve`` does this, because the
    process is about to exit; ``ViewerApp.close`` must not wait for threads it does not own.
    """
    end = time.monotonic() + timeout
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and thread.daemon:
            thread.join(max(0.0, end - time.monotonic()))
