"""The C binding of :class:`host.tracker_batch.BatchTracker` (``host/csrc/tracker_batch.c``
through :mod:`host._native`): the state struct bound to the tracker's arrays, the argument
blocks of ``tb_update`` / ``tb_world`` and the calls bound to fixed arrays.
"""

from __future__ import annotations

import ctypes
import functools
import struct
from collections.abc import Callable

import numpy as np

from host import _native
from host._native import FRAME_FIELDS, QUERY_FIELDS, TRACKER_POINTERS
from host.tracker_config import COUNTERS

__all__ = ["NativeTracker"]

_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)
_BOOL = np.dtype(bool)


class NativeTracker:
    """The C backend's side of :class:`~host.tracker_batch.BatchTracker` (a base class of
    it: ``_lib``, the config and the state arrays are the tracker's)."""

    def _bind(self) -> None:
        """Fill the C struct: the filter constants and the state arrays' addresses.

        The C backend updates those arrays in place, so this runs once, at construction
        (the NumPy backend's full-batch path swaps in new arrays and never calls C).
        """
        cfg = self.config
        st = self._struct = _native.TrackerStruct()
        st.n_fields, st.n_robots, st.n_cameras = self.n_fields, self.n_robots, self.n_cameras
        st.robot_r[:] = self._r2.ravel().tolist()
        st.robot_q[:] = self._q2.ravel().tolist()
        st.robot_init_rate_var[:] = self._init_yaw[10:12].ravel().tolist()
        st.robot_init_yaw_var_no_yaw = float(self._init_no_yaw[7, 0, 0])
        st.robot_timeout = float(cfg.robot_timeout_s)
        st.robot_reset2 = float(cfg.robot_reset_distance_m**2)
        st.robot_max_ext = float(cfg.robot_max_extrapolation_s)
        st.ball_r = self._ball_r
        st.ball_q = float(cfg.ball_accel_psd)
        st.ball_decel = float(cfg.ball_friction_m_s2)
        st.ball_init_var = self._ball_init_var
        st.ball_timeout = float(cfg.ball_timeout_s)
        st.ball_gate = float(cfg.ball_gate_chi2)
        st.ball_window = float(cfg.ball_reset_window_s)
        st.ball_max_speed = float(cfg.ball_max_speed_m_s)
        st.ball_max_ext = float(cfg.ball_max_extrapolation_s)
        st.max_pos = float(cfg.max_abs_position_m)
        st.max_jump = float(cfg.max_clock_jump_s)
        for name in TRACKER_POINTERS:
            arr = getattr(self, name if name in COUNTERS else "_" + name)
            if not (arr.flags.c_contiguous and arr.flags.writeable):
                raise RuntimeError(f"state array {name} is not C-contiguous and writable")
            setattr(st, name, arr.ctypes.data)
        # The per-call argument blocks (int64 members of tb_frame / tb_query), packed by
        # one struct call each; the C calls are bound to the blocks' addresses.
        self._frame = np.zeros(len(FRAME_FIELDS), dtype=np.int64)
        self._query = np.zeros(len(QUERY_FIELDS), dtype=np.int64)
        self._pack_frame = functools.partial(
            struct.Struct(f"={len(FRAME_FIELDS)}q").pack_into, memoryview(self._frame).cast("B"), 0
        )
        self._pack_query = functools.partial(
            struct.Struct(f"={len(QUERY_FIELDS)}q").pack_into, memoryview(self._query).cast("B"), 0
        )
        addr = ctypes.addressof(st)
        self._c_update = functools.partial(self._lib.tb_update, addr, self._frame.ctypes.data)
        self._c_world = functools.partial(self._lib.tb_world, addr, self._query.ctypes.data)

    @staticmethod
    def _c_frame(pack: Callable, arrays: tuple, m: int, fields: int) -> None:
        """Pack a ``tb_frame`` (:data:`host._native.FRAME_FIELDS`) of ``arrays`` (t,
        camera or None, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen)."""
        t, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen = arrays
        addr = _native.data_address
        pack(
            m,
            fields,
            addr(t),
            *t.strides,
            0 if camera is None else addr(camera),
            0 if camera is None else camera.strides[0],
            addr(present),
            *present.strides,
            addr(ball_xy),
            *ball_xy.strides,
            addr(ball_seen),
            *ball_seen.strides,
            addr(robot_xy),
            *robot_xy.strides,
            addr(robot_yaw),
            *robot_yaw.strides,
            addr(robot_seen),
            *robot_seen.strides,
        )

    # The C bindings: ctypes objects holding addresses, rebuilt rather than copied.
    _C_ATTRS = frozenset(
        (
            "_lib",
            "_struct",
            "_frame",
            "_query",
            "_pack_frame",
            "_pack_query",
            "_c_update",
            "_c_world",
        )
    )

    def __getstate__(self) -> dict:
        """The state without the C bindings, so that a tracker pickles and deep-copies."""
        return {k: v for k, v in vars(self).items() if k not in self._C_ATTRS}

    def __setstate__(self, state: dict) -> None:
        """Restore :meth:`__getstate__`'s state; a C tracker binds its new arrays (or, built
        with ``"auto"`` where C does not build now, goes on with NumPy: same state)."""
        vars(self).update(state)
        if self._backend == "c":
            self._backend = self._select_backend(self._requested_backend)
            if self._backend == "c":
                self._bind()

    def _check_bound(self, arrays: tuple, first: int, contiguous: bool) -> None:
        """Check ``arrays`` against the kinds and shapes of :meth:`bound_calls`' arrays
        ``first``, ``first + 1``, ... (frame then query; camera may be None).

        Raises:
            ValueError: an array of another dtype or shape, or not C-contiguous where
                ``contiguous``.
        """
        k, n = self.n_fields, self.n_robots
        f64, b8 = _F64, _BOOL
        kinds = (f64, _I64, b8, f64, b8, f64, f64, b8, f64, f64, b8, f64, b8)
        shapes = ((k,), (k,), (k,), (k, 2), (k,), (k, n, 2), (k, n), (k, n))
        shapes += ((k,), (k, 6), (k,), (k, n, 6), (k, n))
        for i, a in enumerate(arrays, first):
            kind, shape = kinds[i], shapes[i]
            if i == 1 and a is None:
                continue
            if not (
                isinstance(a, np.ndarray)
                and a.dtype == kind
                and a.shape == shape
                and (a.flags.c_contiguous or not contiguous)
            ):
                layout = "C-contiguous " if contiguous else ""
                raise ValueError(f"bound array {i} must be {layout}{kind} of shape {shape}")

    def frame_block(self, frame: tuple) -> np.ndarray:
        """The ``tb_frame`` argument block of an update of all fields from ``frame`` (the
        arrays of :meth:`bound_calls`, views of any strides allowed) where they lie: a C
        caller passes it to ``tb_update`` (:meth:`native_functions`) once the arrays hold a
        frame. The caller keeps the arrays alive.

        Raises:
            ValueError: an array of another dtype or shape.
        """
        self._check_bound(frame, 0, False)
        block = np.zeros(len(FRAME_FIELDS), dtype=np.int64)
        pack = struct.Struct(f"={len(FRAME_FIELDS)}q").pack_into
        self._c_frame(
            functools.partial(pack, memoryview(block).cast("B"), 0), frame, self.n_fields, 0
        )
        return block

    def query_block(self, query: tuple) -> np.ndarray:
        """The ``tb_query`` argument block of the world of all fields (``query`` as for
        :meth:`bound_calls`) for ``tb_world``; the caller keeps the arrays alive.

        Raises:
            ValueError: an array of another dtype, shape or layout.
        """
        self._check_bound(query, 8, True)
        block = np.zeros(len(QUERY_FIELDS), dtype=np.int64)
        pack = struct.Struct(f"={len(QUERY_FIELDS)}q").pack_into
        t_now = query[0]
        self._c_query(functools.partial(pack, memoryview(block).cast("B"), 0), self.n_fields, 0,
                      t_now, *query[1:])  # fmt: skip
        return block

    def native_functions(self) -> tuple[int, int, int] | None:
        """The addresses of ``tb_update``, ``tb_world`` and this tracker's ``tb_tracker``
        struct, for a C caller (``envs/csrc/pipeline.c``'s one-call frame) that calls them
        with :meth:`frame_block` and :meth:`query_block`; None on the NumPy backend. Valid
        while the tracker lives (not across a copy or unpickling)."""
        if self._backend != "c":
            return None
        lib = self._lib

        def fn(f: object) -> int:
            return ctypes.cast(f, ctypes.c_void_p).value

        return fn(lib.tb_update), fn(lib.tb_world), ctypes.addressof(self._struct)

    @staticmethod
    def _c_query(pack: Callable, m: int, fields: int, t_now: np.ndarray, *out: np.ndarray) -> None:
        """Pack a ``tb_query`` (:data:`host._native.QUERY_FIELDS`) at ``t_now`` into the
        outputs ``out``: ball, ball_visible, robots, robot_visible."""
        addr = _native.data_address
        pack(m, fields, addr(t_now), t_now.strides[0], *map(addr, out))

    def _world_c(
        self, idx: slice | np.ndarray, m: int, t_now: np.ndarray, every: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The world query in C: ball (m, 6), ball_visible (m,), robots (m, n, 6),
        robot_visible (m, n) of the fields ``idx`` at ``t_now``."""
        out = (
            np.empty((m, 6)),
            np.empty(m, dtype=bool),
            np.empty((m, self.n_robots, 6)),
            np.empty((m, self.n_robots), dtype=bool),
        )
        if m:
            fields = 0 if every else _native.data_address(idx)
            self._c_query(self._pack_query, m, fields, t_now, *out)
            self._c_world()
        return out

    def bound_calls(
        self, frame: tuple, query: tuple
    ) -> tuple[Callable[[], None], Callable[[], None]]:
        """:meth:`update` and :meth:`world_arrays` of all fields on arrays fixed once, for a
        caller that refills the same arrays every frame (the C backend packs their
        addresses here, once).

        Args:
            frame: ``(t_capture, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw,
                robot_seen)`` as :meth:`update` takes them for all ``K`` fields, of exactly
                its dtypes (float64, int64 or None for camera, bool) and shapes.
            query: ``(t_now, ball, ball_visible, robots, robot_visible)``: (K,) float64
                and the C-contiguous outputs (K, 6) float64, (K,) bool, (K, n, 6) float64,
                (K, n) bool.

        Returns:
            ``(update, world)``: calls without arguments; the first folds the frame the
            arrays hold at call time into the tracks, the second writes the world at
            ``t_now`` into the outputs. Bind again after copying or unpickling the tracker.

        Raises:
            ValueError: an array of another dtype, shape or layout.
        """
        return self.bound_update(frame), self.bound_world(query)

    def bound_update(self, frame: tuple) -> Callable[[], None]:
        """The first call of :meth:`bound_calls` (``frame`` C-contiguous as there).

        Raises:
            ValueError: an array of another dtype, shape or layout.
        """
        self._check_bound(frame, 0, True)
        if self._backend != "c":
            t, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen = frame

            def update() -> None:
                self.update(
                    t, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen, None, camera
                )

            return update
        return self._bound(self._lib.tb_update, self.frame_block(frame), frame)

    def bound_world(self, query: tuple) -> Callable[[], None]:
        """The second call of :meth:`bound_calls`: the world of every field at the time
        ``query[0]`` holds at call time into the outputs ``query[1:]``.

        Raises:
            ValueError: an array of another dtype, shape or layout.
        """
        block = self.query_block(query)
        if self._backend != "c":
            t_now, ball, ball_visible, robots, robot_visible = query

            def world() -> None:
                w = self.world_arrays(t_now)
                ball[:] = w.ball
                ball_visible[:] = w.ball_visible
                robots[:] = w.robots
                robot_visible[:] = w.robot_visible

            return world
        return self._bound(self._lib.tb_world, block, query)

    def _bound(self, fn: Callable, block: np.ndarray, arrays: tuple) -> Callable[[], None]:
        call = functools.partial(fn, ctypes.addressof(self._struct), block.ctypes.data)
        call.keep = (self._struct, block, arrays)  # type: ignore[attr-defined]
        return call
