"""The swarmsim live viewer (``swarmsim serve``), built on viser. See ``docs/viewer.md``.

No viser (and no I/O) in :mod:`swarmsim.viewer.session` (the simulation thread: commands in,
frames out), :mod:`swarmsim.viewer.runspec` (what is run: scenario, seed, results rows),
:mod:`swarmsim.viewer.edits`, :mod:`swarmsim.viewer.commands`, :mod:`swarmsim.viewer.texturework`,
:mod:`swarmsim.viewer.frame`, :mod:`swarmsim.viewer.textures`, :mod:`swarmsim.viewer.legend` and
:mod:`swarmsim.viewer.camera`. viser is imported lazily, by :mod:`swarmsim.viewer.server`,
:mod:`swarmsim.viewer.scene`, :mod:`swarmsim.viewer.panel` and :mod:`swarmsim.viewer.probe` only, so importing
this package (or the core) never needs it.
"""
