"""``swarmsim record``: a headless video of one run's arena (MP4 or GIF), for talks and papers.

A recording only reads the run (``snapshot()``, the world maps, ``predict_map``), so
its run is the run of ``swarmsim run`` with the same scenario and seed: the same
trajectory hash, which :func:`record` returns. Frames are drawn with Pillow from the
viewer's pure-numpy textures (:mod:`swarmsim.viewer.textures`: one home of the colour
maps): the arena layer with y up, every robot at its true size relative to the arena,
filled by belief (a white rim while it disseminates), a readout of the timestep and of
the fraction believing 1 above, and with ``gp_robot`` that robot's GP map beside the
arena. MP4 goes through imageio and the ffmpeg its ``imageio-ffmpeg`` package ships, GIF
through Pillow; both are written to a temporary file beside the target, then renamed.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.viewer import textures
from swarmsim.viewer.frame import LAYERS
from swarmsim.viewer.runspec import Run, RunSpec

#: The video formats by file extension.
FORMATS = (".mp4", ".gif")
#: Height of the readout band above the maps, in pixels (a multiple of 16, as the frame must be).
BAND = 32
#: Cells per side of a GP map panel (GP maps are smooth: drawn with bilinear filtering).
GP_CELLS = 64
BACKGROUND = (255, 255, 255)
TEXT = (20, 20, 20)


@dataclass(frozen=True)
class Options:
    """What a recording shows and how: the arena ``layer`` (a key of the viewer's layers),
    ``every`` steps per frame, ``fps``, the arena's side ``size`` in pixels (a multiple of
    16, so an MP4 needs no rescaling), and the robot whose GP map goes beside the arena."""

    layer: str = "quality"
    every: int = 10
    fps: int = 15
    size: int = 512
    gp_robot: int | None = None


@dataclass(frozen=True)
class Recording:
    """What :func:`record` wrote: the file, its frames and their size, and the run's outcome."""

    path: Path
    frames: int
    width: int
    height: int
    steps_run: int
    trajectory_hash: str
    row_check: str  # for a run of a results row: whether its hash is the row's ("" otherwise)


def check_options(spec: RunSpec, out: Path, options: Options) -> None:
    """One-line :class:`UsageError` for what cannot be recorded (before any step is run)."""
    if out.is_dir():
        raise UsageError(f"--out {out}: is a directory, expected a video file name")
    if out.suffix.lower() not in FORMATS:
        raise UsageError(f"--out {out}: expected a {' or '.join(FORMATS)} file name")
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: folder {out.parent} does not exist")
    if options.layer not in LAYERS:
        raise UsageError(f"--layer {options.layer}: choose one of {', '.join(LAYERS)}")
    if options.size % 16 or not 64 <= options.size <= 4096:
        raise UsageError(f"--size {options.size}: expected a multiple of 16 in 64..4096 pixels")
    if not 1 <= options.fps <= 120:
        raise UsageError(f"--fps {options.fps}: expected 1..120 frames per second")
    count = spec.scenario.swarm.count
    if options.gp_robot is not None and not 0 <= options.gp_robot < count:
        raise UsageError(f"--gp-robot {options.gp_robot}: the swarm has robots 0..{count - 1}")


def _font(px: int):
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


class Painter:
    """Draws the frames of one run (one object per recording: the layer image is cached per map version)."""

    def __init__(self, run: Run, options: Options):
        self.run, self.options = run, options
        self.size = run.scenario.arena.size
        self.scale = options.size / self.size  # pixels per arena unit
        panels = 2 if options.gp_robot is not None else 1
        self.width, self.height = panels * options.size, options.size + BAND
        self._fonts: dict[int, object] = {}
        self._points = textures.grid_points(self.size, GP_CELLS)
        self._layer: tuple[int, Image.Image] | None = None

    def _font(self, px: int):
        if px not in self._fonts:
            self._fonts[px] = _font(px)
        return self._fonts[px]

    def _map(self, image: np.ndarray, smooth: bool = False) -> Image.Image:
        """An ``image[iy, ix]`` texture as a panel, y up (the texture's first row at the bottom)."""
        side = self.options.size
        return Image.fromarray(np.ascontiguousarray(image[::-1])).resize(
            (side, side), Image.Resampling.BILINEAR if smooth else Image.Resampling.NEAREST)

    def _gp(self, robot: int, std: bool = False) -> Image.Image:
        mean, sigma = self.run.sim.predict_map([robot], self._points)
        mean, sigma = (v[0].reshape(GP_CELLS, GP_CELLS) for v in (mean, sigma))
        variance = self.run.scenario.gp.variance
        if std:
            return self._map(textures.std_image(sigma, variance), smooth=True)
        # as the viewer draws it: the mean, faded to grey where the map is unsure
        return self._map(textures.known_mean_image(mean, sigma, variance), smooth=True)

    def _arena(self) -> Image.Image:
        sim, layer = self.run.sim, self.options.layer
        if layer.startswith("gp_"):  # the GP layers change every step
            return self._gp(self.options.gp_robot or 0, std=layer == "gp_std")
        if self._layer is None or self._layer[0] != sim.map_version:
            image = (textures.feature_image(sim.maps.features) if layer == "features"
                     else textures.quality_image(sim.quality_map))
            self._layer = (sim.map_version, self._map(image))
        return self._layer[1].copy()

    def _robots(self, panel: Image.Image, snap) -> None:
        draw = ImageDraw.Draw(panel)
        s, side = self.scale, self.options.size
        r = max(self.run.scenario.robot.radius * s, 1.0)
        rim = max(1, round(r / 4))
        fills = textures.belief_colours(snap.belief)
        for i, (x, y) in enumerate(snap.positions):
            cx, cy = x * s, side - y * s
            outline = textures.MARKER_COLOURS["halo" if snap.state[i] else "outline"]
            draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=tuple(int(c) for c in fills[i]),
                         outline=outline, width=rim)
        if self.options.gp_robot is not None:
            x, y = snap.positions[self.options.gp_robot]
            ring = r + 2 * rim + 1
            draw.ellipse((x * s - ring, side - y * s - ring, x * s + ring, side - y * s + ring),
                         outline=textures.MARKER_COLOURS["selected"], width=rim + 1)

    def frame(self) -> np.ndarray:
        """The current state of the run as an RGB ``(height, width, 3)`` uint8 image."""
        snap = self.run.sim.snapshot()
        canvas = Image.new("RGB", (self.width, self.height), BACKGROUND)
        arena = self._arena()
        self._robots(arena, snap)
        canvas.paste(arena, (0, BAND))
        text = (f"t = {snap.t}   believing 1: {snap.fraction_one:.2f}   "
                f"{LAYERS[self.options.layer]}")
        if self.options.gp_robot is not None:
            canvas.paste(self._gp(self.options.gp_robot), (self.options.size, BAND))
            text += f"   |   robot {self.options.gp_robot}'s GP mean"
        if snap.done:
            text += ("   no consensus" if snap.consensus_belief is None
                     else f"   {snap.outcome} consensus on {snap.consensus_belief}")
        draw = ImageDraw.Draw(canvas)
        px = 16
        while px > 8 and draw.textlength(text, font=self._font(px)) > self.width - 16:
            px -= 1  # a narrow frame: a smaller font rather than a cut readout
        draw.text((8, (BAND - px) // 2), text, fill=TEXT, font=self._font(px))
        return np.asarray(canvas)


class _Mp4:
    """Frames to an MP4 file through imageio's ffmpeg writer (the ffmpeg of imageio-ffmpeg)."""

    def __init__(self, path: Path, fps: int):
        import imageio.v2 as imageio  # only when recording: a slow import

        self._writer = imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264",
                                          pixelformat="yuv420p", macro_block_size=16)

    def append(self, image: np.ndarray) -> None:
        self._writer.append_data(image)

    def close(self) -> None:
        self._writer.close()


def _write_gif(path: Path, images: list[Image.Image], fps: int) -> None:
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(20, round(1000 / fps)), loop=0, optimize=False)
    write_atomic(path, buf.getvalue())


def record(spec: RunSpec, out: str | Path, options: Options = Options(),
           on_step: Callable[[int], None] | None = None) -> Recording:
    """Run ``spec`` to the end and write its video to ``out`` (``.mp4`` or ``.gif``).

    A frame every ``options.every`` steps (and one of the last step); ``on_step(t)`` after
    every step (a progress bar). Bad input raises a one-line :class:`UsageError` before
    the run starts.
    """
    out = Path(out)
    check_options(spec, out, options)
    run = Run(spec.scenario, spec.seed, generation=0)
    painter = Painter(run, options)
    gif = out.suffix.lower() == ".gif"
    frames: list[Image.Image] = []
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    count = 0
    try:
        writer = None if gif else _Mp4(Path(tmp), options.fps)
        try:
            while True:
                sim = run.sim
                if sim.t % options.every == 0 or sim.done:
                    image = painter.frame()
                    if gif:
                        frames.append(Image.fromarray(image).quantize(colors=256, method=Image.Quantize.MEDIANCUT))
                    else:
                        writer.append(image)
                    count += 1
                if sim.done:
                    break
                sim.step()
                if on_step is not None:
                    on_step(sim.t)
        finally:
            if writer is not None:
                writer.close()
        if gif:
            _write_gif(out, frames, options.fps)
        else:  # ffmpeg wrote the temporary file; the result is renamed into place whole
            write_atomic(out, Path(tmp).read_bytes())
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return Recording(out, count, painter.width, painter.height, run.sim.t, run.sim.trajectory_hash,
                     run.row_check(spec))


def describe(rec: Recording) -> str:
    """The line ``swarmsim record`` prints: the file, its frames, the run's steps and hash."""
    line = (f"wrote {rec.path}: {rec.frames} frames of {rec.width}x{rec.height}, {rec.steps_run} steps; "
            f"hash {rec.trajectory_hash}")
    return line + (f" ({rec.row_check})" if rec.row_check else "")

