"""Physics: a pymunk arena with four static walls and one dynamic circle per robot.

Each timestep the controller sets every robot's velocity toward its waypoint
(capped at ``max_speed`` units per step) plus a short-range avoidance term, and
pymunk resolves the remaining contacts. One timestep is ``substeps`` calls of
``space.step(1 / substeps)``, so velocities are in units per timestep.
Bodies are read and written in chipmunk's own body records (their layout checked against
pymunk's batch API when the arena is made), else through that batch API.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch as pbatch
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _chipmunk

from swarmsim.jit import arg
from swarmsim.kernels import motion as kmotion

WALL_THICKNESS = 2.0
COLLISION_SLOP = 0.05
#: Byte offsets of the position ``p`` and the velocity ``v`` in chipmunk's ``struct cpBody`` (two
#: function pointers and m, m_inv, i, i_inv, cog come first); :class:`Arena` checks them on every body.
BODY_P, BODY_V = 64, 80
_cp_space_step = _chipmunk.cpSpaceStep
_cp_each_body = _chipmunk.cpSpaceEachBody


def substeps_for(max_speed: float, requested: int | str = "auto") -> int:
    """Physics sub-steps per timestep: ``requested``, or for ``"auto"`` the fewest that keep a
    closing pair's approach per sub-step (2 max_speed / substeps) within the collision slop."""
    if requested != "auto":
        return int(requested)
    return max(1, math.ceil(2.0 * max_speed / COLLISION_SLOP - 1e-9))


def place_robots(count: int, size: float, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Uniformly random, non-overlapping start positions (rejection sampling on a grid)."""
    cell = 2.0 * radius
    grid: dict[tuple[int, int], list[int]] = {}
    out = np.empty((count, 2))
    lo, hi = radius, size - radius
    placed = 0
    attempts = 0
    limit = 1000 * count + 10000
    while placed < count:
        attempts += 1
        if attempts > limit:
            raise ValueError(f"could not place {count} robots of radius {radius} in a {size}x{size} arena")
        p = rng.uniform(lo, hi, size=2)
        gx, gy = int(p[0] // cell), int(p[1] // cell)
        ok = True
        for nx in (gx - 1, gx, gx + 1):
            for ny in (gy - 1, gy, gy + 1):
                for j in grid.get((nx, ny), ()):
                    if (out[j, 0] - p[0]) ** 2 + (out[j, 1] - p[1]) ** 2 < cell * cell:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            out[placed] = p
            grid.setdefault((gx, gy), []).append(placed)
            placed += 1
    return out


def steer(
    positions: np.ndarray,
    waypoints: np.ndarray,
    pair_i: np.ndarray,
    pair_j: np.ndarray,
    pair_d: np.ndarray,
    max_speed: float,
    avoid_distance: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Velocities toward the waypoints plus repulsion from robots closer than ``avoid_distance``.

    ``pair_i, pair_j, pair_d`` list unordered pairs (i < j) with their distances; pairs
    beyond ``avoid_distance`` are ignored. The result is capped at ``max_speed``. Each robot
    heads for its waypoint at ``min(distance, max_speed)``; a pair closer than
    ``avoid_distance`` pushes both apart along their line with speed
    ``max_speed * (avoid_distance - d) / avoid_distance`` (compiled:
    :func:`swarmsim.kernels.motion.steer`). Written into ``out`` (N, 2) if given (such as
    :attr:`Arena.velocity`), else into a fresh array; returns it.
    """
    positions = arg(positions, np.float64)
    out = np.empty(positions.shape) if out is None else out
    kmotion.steer(positions, arg(waypoints, np.float64), arg(pair_i, np.int64), arg(pair_j, np.int64),
                  arg(pair_d, np.float64), float(max_speed), float(avoid_distance), out)
    return out


class Arena:
    """The pymunk space: static walls around ``[0, size]^2`` and the robots' bodies.

    Bodies are read and written through pymunk's batch buffers, by chipmunk's body iterator
    with the batch module's own iterator functions (what ``pymunk.batch.get_space_bodies`` and
    ``set_space_bodies`` call) and their arguments made once, not on every call. Those are
    pymunk's internals: pyproject.toml pins pymunk to the minor version tested.
    """

    def __init__(self, size: float, start: np.ndarray, radius: float, substeps: int = 20):
        self.size = float(size)
        self.radius = float(radius)
        self.substeps = int(substeps)
        self.count = len(start)
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.collision_slop = COLLISION_SLOP
        self.space.iterations = 10
        self._add_walls()
        self.bodies = []
        for x, y in start:
            body = pymunk.Body(1.0, float("inf"))
            body.position = (float(x), float(y))
            shape = pymunk.Circle(body, self.radius)
            shape.elasticity = 0.0
            shape.friction = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
        self._buffer = pbatch.Buffer()
        self._order = self._batch_order()
        self._is_robot = self._order >= 0
        self._robot_order = self._order[self._is_robot]
        self._rows = np.zeros((len(self._order), 2))
        self._velocities = pbatch.Buffer()  # reads the velocities from _rows itself (set in place)
        self._velocities.set_float_buf(self._rows)
        self._get = self._batch_data(pbatch.BodyFields.POSITION, self._buffer, "pmSpaceBodyGetIteratorFuncBatched")
        self._set = self._batch_data(pbatch.BodyFields.VELOCITY, self._velocities,
                                     "pmSpaceBodySetIteratorFuncBatched")
        self._read_rows = np.empty((0, 2))  # the position records, a view of the read buffer's memory
        self._read_at = None  # that memory's address, checked before every read
        # The usual case: the robots' records come first, in order, and then the static body's.
        self._in_order = bool(np.array_equal(self._order[: self.count], np.arange(self.count))
                              and (self._order[self.count:] < 0).all())
        #: The velocities :meth:`set_velocities` sends, (count, 2): filling it in place (``steer``'s
        #: ``out``) and passing it saves a copy. In the usual order it is the send buffer itself.
        self.velocity = self._rows[: self.count] if self._in_order else np.zeros((self.count, 2))
        self._direct = self._body_fields()  # (memory, where each body's p is, where its v is), or None

    def _body_fields(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The robots' position and velocity fields in chipmunk's own body records: a float64 view
        from the lowest body's address over the bodies, and each robot's index of ``p`` and of
        ``v`` in it (offsets :data:`BODY_P` and :data:`BODY_V` of ``struct cpBody``), so that
        :meth:`positions` and :meth:`set_velocities` are one compiled loop each instead of
        chipmunk's body iterator. Checked here on every body against the batch API (the
        positions, and velocities set through it and read back); None if any differs (another
        layout): the batch API then stays."""
        if self.count == 0:
            return None
        address = np.array([int(_ffi.cast("uintptr_t", body._body)) for body in self.bodies], dtype=np.int64)
        base = int(address.min())
        if (address % 8).any():
            return None
        span = int(address.max()) - base + BODY_V + 16
        memory = np.frombuffer(_ffi.buffer(_ffi.cast("char *", base), span), dtype=np.float64)
        at_p, at_v = (address - base + BODY_P) // 8, (address - base + BODY_V) // 8
        out = np.empty((self.count, 2))
        kmotion.read_pairs(memory, at_p, out)
        if not np.array_equal(out, self._batch_positions()):
            return None
        probe = np.stack([np.arange(self.count) + 0.5, -np.arange(self.count) - 0.25], axis=1)
        self._batch_velocities(probe)
        kmotion.read_pairs(memory, at_v, out)
        self._batch_velocities(np.zeros((self.count, 2)))  # as made (the bodies start at rest)
        return (memory, at_p, at_v) if np.array_equal(out, probe) else None

    def _add_walls(self) -> None:
        s, t = self.size, WALL_THICKNESS
        # Thick segments whose inner surface lies exactly on the arena boundary.
        walls = [((-t, -t), (s + t, -t)), ((-t, s + t), (s + t, s + t)), ((-t, -t), (-t, s + t)), ((s + t, -t), (s + t, s + t))]
        for a, b in walls:
            seg = pymunk.Segment(self.space.static_body, a, b, t)
            seg.elasticity = 0.0
            seg.friction = 0.0
            self.space.add(seg)

    def _batch_order(self) -> np.ndarray:
        """Robot index of each batch record (pymunk's native order need not be insertion order)."""
        buf = pbatch.Buffer()
        pbatch.get_space_bodies(self.space, pbatch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(memoryview(buf.int_buf()).cast("B"), dtype=np.uintp).copy()
        index = {body.id: k for k, body in enumerate(self.bodies)}
        # The static body can appear among the records; -1 marks records that are not robots.
        return np.array([index.get(int(i), -1) for i in ids], dtype=np.intp)

    def _batch_data(self, fields: pbatch.BodyFields, buffer: pbatch.Buffer, iterator: str) -> tuple:
        """The body iterator's arguments for ``fields`` over ``buffer``'s arrays (kept alive here)."""
        data = _ffi.new("pmBatchedData *")
        data.fields = fields.value
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        return self.space._space, _ffi.addressof(_chipmunk, iterator), data

    def positions(self) -> np.ndarray:
        """A fresh ``(count, 2)`` array of robot positions."""
        if self._direct is not None:
            out = np.empty((self.count, 2))
            kmotion.read_pairs(self._direct[0], self._direct[1], out)
            return out
        return self._batch_positions()

    def _batch_positions(self) -> np.ndarray:
        """:meth:`positions` through pymunk's batch API."""
        floats = self._buffer._float_arr
        floats.num = 0  # what Buffer.clear does to the float records (positions write no ints)
        _cp_each_body(*self._get)
        if floats.arr != self._read_at:  # first read, or the records moved: view them afresh
            self._read_at = floats.arr
            size = _ffi.sizeof("cpFloat") * floats.num
            self._read_rows = np.frombuffer(_ffi.buffer(floats.arr, size), dtype=np.float64).reshape(-1, 2)
        rows = self._read_rows
        if self._in_order:
            return rows[: self.count].copy()
        out = np.empty((self.count, 2))
        out[self._robot_order] = rows[self._is_robot]
        return out

    def set_velocities(self, velocity: np.ndarray) -> None:
        """Set every robot's velocity (units per timestep); ``velocity`` may be :attr:`velocity`.

        Written into the bodies' records as ``cpBodySetVelocity`` writes them; it also wakes a
        sleeping body, and this space never sleeps (its ``sleep_time_threshold`` stays infinite)."""
        if self._direct is not None and self.space.sleep_time_threshold == math.inf:
            kmotion.write_pairs(self._direct[0], self._direct[2], arg(velocity, np.float64))
            if velocity is not self.velocity:
                self.velocity[:] = velocity
            return
        self._batch_velocities(velocity)

    def _batch_velocities(self, velocity: np.ndarray) -> None:
        """:meth:`set_velocities` through pymunk's batch API."""
        if velocity is not self.velocity:
            self.velocity[:] = velocity
        if not self._in_order:
            self._rows[self._is_robot] = self.velocity[self._robot_order]
        floats = self._velocities._float_arr
        floats.num = 0  # the setter reads the records from the start (as set_space_bodies does)
        _cp_each_body(*self._set)
        floats.num = self._rows.size

    def step(self) -> None:
        """Advance one timestep: ``substeps`` calls of chipmunk's ``cpSpaceStep``.

        The C step directly: ``Space.step`` adds only the bookkeeping of callbacks and of
        bodies added or removed during a step, which this arena never has (tests check
        that both give the same positions bit for bit).
        """
        dt = 1.0 / self.substeps
        step, space = _cp_space_step, self.space._space
        for _ in range(self.substeps):
            step(space, dt)
