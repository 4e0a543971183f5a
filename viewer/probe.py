"""A minimal viser websocket client, for tests and benchmarks (not used by the viewer).

:class:`Probe` connects like a browser would (same subprotocol, a camera message so
that viser registers it as a client), decodes every window the server sends, and
keeps the latest state of the GUI elements by label: markdown and HTML text, input
values, element ids, visibility. It can send GUI updates and button clicks (also of
button groups), including malformed ones, and camera poses, and can drop its TCP
connection abruptly to mimic a browser that dies mid-frame.
"""

from __future__ import annotations

import html
import re
import socket
import struct
import threading
import time
from typing import Any

import numpy as np


def _decode_window(raw: bytes) -> list[dict]:
    """The messages of one server window (viser's hybrid zstd+msgpack wire format)."""
    import msgspec  # viser's own dependencies, lazily like viser
    import zstandard

    compressed_size = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + compressed_size],
                                                    max_output_size=int.from_bytes(raw[0:8], "little"))
    return list(msgspec.msgpack.decode(inner)["messages"])


class Probe:
    """A headless viser client of ``ws://host:port``; use as a context manager."""

    def __init__(self, host: str, port: int, timeout: float = 20.0):
        import viser
        from websockets.sync.client import connect

        self.windows = 0
        self.bytes = 0
        self.messages: dict[str, int] = {}
        self.last: dict[str, dict] = {}  # message type -> the latest message of that type
        self.uuid_by_label: dict[str, str] = {}
        self.kind_by_uuid: dict[str, str] = {}
        self.values: dict[str, Any] = {}  # uuid -> latest value
        self.texts: dict[str, str] = {}  # uuid -> latest markdown or HTML content
        self.visible: dict[str, bool] = {}  # uuid -> visible
        self.closed = threading.Event()
        self._lock = threading.Lock()
        self._ws = connect(f"ws://{host}:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                           open_timeout=timeout, max_size=None, compression=None)
        self._send_camera()
        self._thread = threading.Thread(target=self._receive, name="probe", daemon=True)
        self._thread.start()

    # -- receiving -------------------------------------------------------------------------------

    def _receive(self) -> None:
        try:
            for raw in self._ws:
                if isinstance(raw, str):
                    continue
                messages = _decode_window(raw)
                with self._lock:
                    self.windows += 1
                    self.bytes += len(raw)
                    for m in messages:
                        self._absorb(m)
        except Exception:
            pass
        finally:
            self.closed.set()

    def _absorb(self, m: dict) -> None:
        kind = m.get("type", "?")
        self.messages[kind] = self.messages.get(kind, 0) + 1
        self.last[kind] = m
        if kind.startswith("Gui") and "uuid" in m and "props" in m:
            props = m["props"]
            label = props.get("label")
            if label is not None:
                self.uuid_by_label[label] = m["uuid"]
            self.kind_by_uuid[m["uuid"]] = kind
            if "value" in m:
                self.values[m["uuid"]] = m["value"]
            self._props(m["uuid"], props)
        elif kind == "GuiUpdateMessage":
            updates = m.get("updates", {})
            if "value" in updates:
                self.values[m["uuid"]] = updates["value"]
            self._props(m["uuid"], updates)

    def _props(self, uuid: str, props: dict) -> None:
        for name in ("_markdown", "content"):
            if name in props:
                self.texts[uuid] = props[name]
        if "visible" in props:
            self.visible[uuid] = bool(props["visible"])

    # -- reading ---------------------------------------------------------------------------------

    def value(self, label: str) -> Any:
        """The latest value of the GUI input labelled ``label``."""
        with self._lock:
            return self.values.get(self.uuid_by_label[label])

    def find_text(self, pattern: str, visible_only: bool = True) -> re.Match | None:
        """The first markdown or HTML element matching ``pattern`` (a regex), searched as plain text."""
        with self._lock:
            texts = [t for u, t in self.texts.items() if self.visible.get(u, True) or not visible_only]
        for text in texts:
            match = re.search(pattern, html.unescape(re.sub(r"<[^>]+>", " ", text)).replace("**", ""))
            if match:
                return match
        return None

    def timestep(self) -> int | None:
        """The viewer's timestep readout, as this client last saw it."""
        match = self.find_text(r"timestep +(\d+) +of")
        return int(match.group(1)) if match else None

    def wait_for(self, predicate, timeout: float = 20.0, interval: float = 0.05) -> bool:
        """Poll ``predicate()`` until it is truthy or ``timeout`` passes."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if predicate():
                    return True
            except (KeyError, TypeError, ValueError):
                pass
            time.sleep(interval)
        return False

    # -- sending ---------------------------------------------------------------------------------

    def send(self, message) -> None:
        """Send a viser message object."""
        import msgspec

        self._ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def send_raw(self, data: bytes) -> None:
        """Send arbitrary bytes (e.g. a frame that is not a viser message at all)."""
        self._ws.send(data)

    def _send_camera(self) -> None:
        from viser import _messages

        self.send(_messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 10.0), fov=1.0, near=0.01, far=1000.0,
            image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0)))

    def set_value(self, label: str, value: Any) -> None:
        """Send a GUI update for the input labelled ``label`` (any value, even a malformed one)."""
        from viser import _messages

        self.send(_messages.GuiUpdateMessage(self.uuid_by_label[label], {"value": value}))

    def click(self, label: str, option: str | None = None) -> None:
        """Press the button labelled ``label``, or button ``option`` of the button group ``label``."""
        self.set_value(label, True if option is None else option)

    def send_camera(self, position, look_at, up=(0.0, 1.0, 0.0), aspect: float = 4 / 3) -> None:
        """Report a camera pose to the server, as a browser does after the user moves the view."""
        from viser import _messages, transforms

        position, look_at, up = (np.asarray(v, dtype=float) for v in (position, look_at, up))
        z = (look_at - position) / np.linalg.norm(look_at - position)  # viser's camera looks along +z,
        y = -(up - (up @ z) * z)  # with +y down the screen (OpenCV)
        y /= np.linalg.norm(y)
        wxyz = transforms.SO3.from_matrix(np.stack([np.cross(y, z), y, z], axis=1)).wxyz
        height = 600
        self.send(_messages.ViewerCameraMessage(
            wxyz=tuple(map(float, wxyz)), position=tuple(map(float, position)), fov=1.0, near=0.01, far=1000.0,
            image_height=height, image_width=int(height * aspect), look_at=tuple(map(float, look_at)),
            up_direction=tuple(map(float, up))))

    # -- closing ---------------------------------------------------------------------------------

    def abort(self) -> None:
        """Drop the TCP connection without a websocket close handshake (a crashed browser)."""
        try:
            sock = self._ws.socket
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            sock.shutdown(socket.SHUT_RDWR)
            sock.close()
        except OSError:
            pass
        self.closed.wait(5.0)

    def close(self) -> None:
        """Close the websocket politely."""
        try:
            self._ws.close()
        except Exception:
            pass
        self._thread.join(5.0)

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
