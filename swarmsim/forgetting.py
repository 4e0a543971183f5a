"""Maps that forget (docs/model.md, "Maps that forget"): the definitions both GP backends share.

The paper stores the time of every observation ({P, Q, T}) and never uses it. Two
standard ways to use it, both off by default (``None``), so a run without them is the
run of the paper's model:

- ``gp.max_age`` (steps): an observation is *expired* once ``now - t > max_age``. A full
  store replaces its oldest expired observation first (Algorithm 4 decides only when
  none is expired), and no fit uses an expired observation.
- ``gp.time_scale`` (steps): the kernel becomes spatio-temporal,
  ``k((p, t), (p', t')) = variance * Matern(|p - p'|) * exp(-|t - t'| / time_scale)``,
  and the map is predicted at the current time ``now``, so an observation made ``dt``
  steps ago counts with weight ``exp(-dt / time_scale)`` in the cross-covariances.

The ``sklearn`` backend's matching covariance is :func:`swarmsim.sklearn_covariance.oracle_covariance`.
"""

from __future__ import annotations

import numpy as np


def expired(times: np.ndarray, now: int, max_age: int | None) -> np.ndarray:
    """Which observations made at ``times`` are older than ``max_age`` steps at ``now``."""
    if max_age is None:
        return np.zeros(np.shape(times), dtype=bool)
    return now - np.asarray(times) > max_age


def time_factor(dt: np.ndarray, time_scale: float | None) -> np.ndarray:
    """``exp(-|dt| / time_scale)``, the temporal factor of the kernel (1 without a time scale)."""
    dt = np.asarray(dt, dtype=np.float64)
    if time_scale is None:
        return np.ones_like(dt)
    return np.exp(-np.abs(dt) / time_scale)


def oldest_expired(times: np.ndarray, count: int, now: int, max_age: int | None) -> int:
    """The slot a full store replaces first: its oldest expired observation (the lowest slot
    among equally old ones), or -1 when none is expired."""
    if max_age is None or count == 0:
        return -1
    slot = int(np.argmin(times[:count]))
    return slot if now - int(times[slot]) > max_age else -1
