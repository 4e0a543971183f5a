"""Durable file output: every result file is written to a temp file, fsynced, then renamed;
the trace CSV of ``swarmsim run --trace`` and a dynamic run's map history beside it."""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from swarmsim.outcomes import TRACE_COLUMNS, Trace


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees either the old file or the whole new one."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def trace_csv(trace: Trace) -> str:
    """The trace as CSV text with a header row."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(TRACE_COLUMNS)
    for row in trace.rows():
        writer.writerow(["" if isinstance(v, float) and math.isnan(v) else v for v in row])
    return buf.getvalue()


def map_history_path(trace_path: str | Path) -> Path:
    """Where the map history of a trace goes: ``run.csv`` -> ``run.maps.npz`` beside it."""
    trace_path = Path(trace_path)
    return trace_path.with_name(f"{trace_path.stem}.maps.npz")


def write_trace_csv(path: str | Path, trace: Trace) -> list[Path]:
    """Write a trace CSV atomically and, for a dynamic run, its map history beside it (compressed
    ``.npz`` of :meth:`swarmsim.outcomes.MapHistory.arrays`); returns the files written."""
    write_atomic(path, trace_csv(trace))
    written = [Path(path)]
    if trace.maps is not None:
        buf = io.BytesIO()
        np.savez_compressed(buf, **trace.maps.arrays())
        write_atomic(map_history_path(path), buf.getvalue())
        written.append(map_history_path(path))
    return written
