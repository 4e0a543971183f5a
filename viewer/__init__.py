"""The swarmsim live viewer (``swarmsim serve``), built on viser.

Modules:

- :mod:`viewer.textures` -- numpy maps to RGB images (no viser);
- :mod:`viewer.runner` -- the simulation thread: commands in, frames out (no viser);
- :mod:`viewer.scene` -- the viser scene and GUI that draw the frames;
- :mod:`viewer.server` -- :func:`~viewer.server.serve` and :class:`~viewer.server.ViewerApp`;
- :mod:`viewer.probe` -- a headless viser websocket client for tests and benchmarks.

viser is imported lazily, by :mod:`viewer.server` and :mod:`viewer.scene` only, so
importing this package (or the core) never needs it. See ``docs/viewer.md``.
"""
