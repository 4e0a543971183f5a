"""The swarmsim live viewer (``swarmsim serve``), built on viser. See ``docs/viewer.md``.

No viser (and no I/O) in :mod:`viewer.session` (the simulation thread: commands in,
frames out), :mod:`viewer.runspec` (what is run: scenario, seed, results rows),
:mod:`viewer.edits`, :mod:`viewer.commands`, :mod:`viewer.texturework`,
:mod:`viewer.frame`, :mod:`viewer.textures`, :mod:`viewer.legend` and
:mod:`viewer.camera`. viser is imported lazily, by :mod:`viewer.server`,
:mod:`viewer.scene`, :mod:`viewer.panel` and :mod:`viewer.probe` only, so importing
this package (or the core) never needs it.
"""
