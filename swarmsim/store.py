"""The observation store of every robot (Algorithm 4), its offers applied late.

A robot keeps at most ``gp.capacity`` observations (position, obs_c, time). Below
capacity a new observation is appended. At capacity, if the new point's distance to its
nearest stored point is greater than the smallest nearest-neighbour distance inside the
store, one of the two points of that closest pair (chosen at random) is replaced by it
(:mod:`swarmsim.kernels.store`). The GP maps (:mod:`swarmsim.commsmap`) are fitted to it.
"""

from __future__ import annotations

import numpy as np

from swarmsim import jit
from swarmsim.jit import arg
from swarmsim.kernels import store as kstore


class ObservationStore:
    """Stores of all robots as arrays: ``pos (N, cap, 2)``, ``value``, ``time``, ``count``.

    ``version[i]`` is bumped on every change of robot i's store and ``slot_version[i, s]``
    whenever slot s is written; ``nn_dist[i, s]`` is the distance from slot s to its
    nearest other stored point (inf if none). Distances are ``sqrt(dx^2 + dy^2)``.

    Offers are applied late: :meth:`add` draws the step's uniforms and logs the offers, each
    robot's pending ones together (:func:`swarmsim.kernels.store.log_offers`), and the log is
    applied robot by robot (:func:`swarmsim.kernels.store.apply_logged`) when any array is read,
    or every :attr:`LOG_STEPS` steps; the GP kernels apply only the offers of the robots they read
    (:meth:`gp_arrays`). A robot's store is then read once for many offers, and its offers from
    one stretch of memory; the arrays read are those step-by-step offers would have left.
    """

    LOG_STEPS = 32
    _ARRAYS = ("pos", "value", "time", "count", "version", "slot_version", "nn_dist", "closest")

    def __init__(self, count: int, capacity: int, max_age: int | None = None):
        jit.load()
        self.capacity = int(capacity)
        self.max_age = max_age  # gp.max_age: a full store replaces its oldest expired observation first
        self.now = 0  # the step the maps are read at (set by the simulation; forgetting uses it)
        self._pos = np.zeros((count, capacity, 2))
        self._xs = np.zeros((count, capacity))  # the positions' x and y apart: the kernel's passes read these
        self._ys = np.zeros((count, capacity))
        self._value = np.zeros((count, capacity))
        self._time = np.zeros((count, capacity), dtype=np.int64)
        self._count = np.zeros(count, dtype=np.int64)
        self._version = np.zeros(count, dtype=np.int64)
        self._slot_version = np.zeros((count, capacity), dtype=np.int64)
        self._nn_dist = np.full((count, capacity), np.inf)
        self._closest = np.zeros(count, dtype=np.int64)  # first slot of the smallest nn_dist
        self._held = np.zeros(count, dtype=np.int64)  # count once the log is applied
        self._hint = np.full(count, -1, dtype=np.int64)  # the slot that kept out (or took) the last offer
        self._all = np.arange(count, dtype=np.int64)
        self._scratch = _scratch(capacity)
        self._clear_log()

    def _clear_log(self) -> None:
        """An empty log (:meth:`_grow_log` makes its room)."""
        self._log = np.empty((len(self._count), 0, _RECORD))
        self._pending = np.zeros(len(self._count), dtype=np.int64)  # each robot's logged offers
        self._logged = 0  # offers in the log, not applied
        self._log_steps = 0  # steps logged since the log was last applied to every robot

    def _grow_log(self) -> None:
        """Room for :attr:`LOG_STEPS` offers per robot (at most one a step), the logged ones kept."""
        grown = np.empty((len(self._count), self.LOG_STEPS, _RECORD))
        grown[:, :self._log.shape[1]] = self._log
        self._log = grown

    def add(self, idx: np.ndarray, points: np.ndarray, values: np.ndarray, t: int, rng: np.random.Generator,
            words: np.ndarray | None = None) -> None:
        """Offer one observation to each robot in ``idx`` (distinct robots; Algorithm 4).

        Draws one uniform per robot that is at capacity, whether or not it replaces: in the
        compiled call if ``words`` (``rng``'s state words, :func:`swarmsim.rng.state_words`) are given.
        """
        if len(idx) == 0:
            return
        idx, points, values = arg(idx, np.int64), arg(points, np.float64), arg(values, np.float64)
        if points.shape != (len(idx), 2) or values.shape != idx.shape:  # the kernel reads them unchecked
            raise ValueError(f"{len(idx)} robots need points (k, 2) and values (k,), not {points.shape} and "
                             f"{values.shape}")
        held, capacity, log, pending = self.log_room()
        if words is not None:
            kstore.log_offers_drawn(idx, points, values, int(t), words, held, capacity, log, pending)
        else:
            full = kstore.count_full(idx, held, capacity)
            kstore.log_offers(idx, points, values, int(t), rng.random(full) if full else _NO_DRAWS, held, capacity,
                              log, pending)
        self.logged(len(idx))

    def log_room(self) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
        """The arguments of :func:`swarmsim.kernels.store.log_offers` after ``u`` (``held``, the
        capacity, the log and the pending counts), with room for one more step's offers; a kernel
        that logs the step's offers itself is followed by :meth:`logged`."""
        if self._log.shape[1] < self.LOG_STEPS:
            self._grow_log()
        return self._held, self.capacity, self._log, self._pending

    def logged(self, offers: int) -> None:
        """Account for the ``offers`` offers (to distinct robots) one step logged; none: as no step."""
        if offers:
            self._logged += offers
            self._log_steps += 1
            if self._log_steps >= self.LOG_STEPS:
                self.flush()

    def flush(self, robots: np.ndarray | None = None) -> None:
        """Apply the logged offers (reading any array does), or only those of ``robots`` (what the
        GP kernels read of them is then up to date; the others' offers stay logged)."""
        if not self._logged:
            return
        pos = self._pos
        self._logged -= kstore.apply_logged(self._all if robots is None else arg(robots, np.int64), self._pending,
                                            self._log, self._hint, pos.reshape((len(pos), -1)), self._xs, self._ys, self._value,
                                            self._time, self._count, self._version, self._slot_version,
                                            self._nn_dist, self._closest,
                                            -1 if self.max_age is None else int(self.max_age), *self._scratch)
        if self._logged == 0:
            self._log_steps = 0

    def view(self, idx: np.ndarray) -> ObservationStore:
        """The stores of robots ``idx`` (row r: robot idx[r]), copied."""
        out = object.__new__(ObservationStore)
        out.capacity, out.now, out.max_age = self.capacity, self.now, self.max_age
        for name in self._ARRAYS:
            setattr(out, "_" + name, getattr(self, name)[idx])
        out._xs, out._ys = self._xs[idx], self._ys[idx]
        out._held = out._count.copy()
        out._hint = np.full(len(out._count), -1, dtype=np.int64)
        out._all = np.arange(len(out._count), dtype=np.int64)
        out._scratch = _scratch(self.capacity)
        out._clear_log()
        return out

    def gp_arrays(self, robots: np.ndarray | None = None) -> tuple:
        """``pos, value, time, count, version, slot_version`` (the GP kernels' arguments), the logged
        offers applied first: only those of ``robots`` if given (the kernels then read only theirs)."""
        if self._logged:
            self.flush(robots)
        return self._pos, self._value, self._time, self._count, self._version, self._slot_version

    def observations(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of robot i's stored positions, values and times."""
        n = int(self.count[i])
        return self.pos[i, :n].copy(), self.value[i, :n].copy(), self.time[i, :n].copy()


def _read(name: str) -> property:
    def get(self):
        if self._logged:
            self.flush()
        return getattr(self, "_" + name)

    return property(get, doc=f"The stores' ``{name}`` array (the logged offers applied first).")


for _name in ObservationStore._ARRAYS:
    setattr(ObservationStore, _name, _read(_name))


_RECORD = 5  # a logged offer: x, y, value, step, draw (NaN: no draw)


def _scratch(capacity: int) -> tuple[np.ndarray, ...]:
    """The store kernel's scratch rows: squares, other squares, flags (padded to whole words) and
    the same flags as 64-bit words, lost slots."""
    flag = np.zeros(8 * ((capacity + 7) // 8), dtype=bool)
    return np.empty(capacity), np.empty(capacity), flag, flag.view(np.uint64), np.empty(capacity, dtype=np.int64)


_NO_DRAWS = np.empty(0)
