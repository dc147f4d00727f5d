"""The host's tracker for one field, fed with SSL-Vision frames.

:class:`Tracker` is the one-field view (``K = 1``) of :class:`host.tracker_batch.BatchTracker`,
the tracker written once over arrays (its module docstring states the models, gates, resets,
timeouts and entry checks). What the view adds is the host's side of SSL-Vision: it takes
:class:`host.world_state.Detection` frames (decoded by :mod:`host.vision_io`, or the simulator's
vision model) whose robots come by team and id, in any number, from several cameras. Its
rows are every (team, id) slot, blue then yellow, each by id; :meth:`Tracker.world_arrays`
reports the slots ever seen. Ids above ``max_robot_id`` and repeated ids within a frame are
counted (``unknown_ids``, ``duplicate_ids``) and ignored; each camera id gets a camera clock
of its own (the first ``max_cameras`` ids met; frames of further cameras are counted in
``unknown_cameras`` and ignored).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from host.tracker_batch import _COUNTERS, BatchTracker, TrackerConfig
from host.world_state import BLUE, YELLOW, Detection, WorldArrays, WorldState

__all__ = ["Tracker", "TrackerConfig"]

_HOST_COUNTERS = ("unknown_ids", "duplicate_ids", "unknown_cameras")


class Tracker:
    """Kalman-filter tracker for the ball and both teams' robots of one field.

    Attributes:
        config: the parameters.
        backend: the batch tracker's backend (``"c"`` or ``"numpy"``).
        frames, stale_frames, stale_measurements, robot_resets, ball_outliers, ball_resets,
        bad_times, bad_positions, bad_orientations, clock_outliers, clock_jumps: the batch
            tracker's counters of this field (see :class:`~host.tracker_batch.BatchTracker`).
        unknown_ids: robot detections with an id above ``max_robot_id`` (ignored).
        duplicate_ids: repeated ids of one team within a frame (all but the first ignored).
        unknown_cameras: frames from a camera beyond the first ``max_cameras`` (ignored).
    """

    def __init__(self, config: TrackerConfig | None = None, backend: str = "auto") -> None:
        """Create an empty tracker.

        Args:
            config: parameters; ``TrackerConfig()`` (RC2021 figures) when None.
            backend: the batch tracker's backend (``"auto"``, ``"c"``, ``"numpy"``).
        """
        self.config = cfg = config if config is not None else TrackerConfig()
        self._per_team = per_team = cfg.max_robot_id + 1
        n = 2 * per_team
        ids = np.tile(np.arange(per_team, dtype=np.int64), 2)
        team = np.repeat(np.array([BLUE, YELLOW], dtype=np.int8), per_team)
        self._batch = BatchTracker(cfg, 1, ids, team, backend=backend, n_cameras=cfg.max_cameras)
        # The frame and query arrays the batch tracker reads and writes, refilled per call.
        self._in = (
            np.zeros(1),  # t_capture
            np.zeros(1, dtype=np.int64),  # camera
            np.ones(1, dtype=bool),  # present
            np.zeros((1, 2)),  # ball_xy
            np.zeros(1, dtype=bool),  # ball_seen
            np.zeros((1, n, 2)),  # robot_xy
            np.zeros((1, n)),  # robot_yaw
            np.zeros((1, n), dtype=bool),  # robot_seen
        )
        self._out = (
            np.zeros(1),  # t_now
            np.zeros((1, 6)),  # ball
            np.zeros(1, dtype=bool),  # ball_visible
            np.zeros((1, n, 6)),  # robots
            np.zeros((1, n), dtype=bool),  # robot_visible
        )
        self._bind()
        self.reset()

    def _bind(self) -> None:
        """The batch tracker's bound calls and flat views of the arrays they read."""
        self._c_update, self._c_world = self._batch.bound_calls(self._in, self._out)
        t, cam, _, ball, ball_seen, xy, yaw, seen = self._in
        self._mt = memoryview(t).cast("B").cast("d")
        self._mcam = memoryview(cam).cast("B").cast("q")
        self._mball = memoryview(ball).cast("B").cast("d")
        self._mball_seen = memoryview(ball_seen).cast("B")
        self._mxy = memoryview(xy).cast("B").cast("d")
        self._myaw = memoryview(yaw).cast("B").cast("d")
        self._mseen = memoryview(seen).cast("B")
        self._mt_now = memoryview(self._out[0]).cast("B").cast("d")
        self._frames = memoryview(self._batch.frames).cast("B").cast("q")
        self._jumps = memoryview(self._batch.clock_jumps).cast("B").cast("q")

    _VIEWS = ("_c_update", "_c_world", "_mt", "_mcam", "_mball", "_mball_seen", "_mxy")
    _VIEWS += ("_myaw", "_mseen", "_mt_now", "_frames", "_jumps")

    def __getstate__(self) -> dict:
        """The state without the bound calls and views (rebuilt on unpickling)."""
        return {k: v for k, v in vars(self).items() if k not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self._bind()

    def reset(self) -> None:
        """Forget every track and camera and zero the counters."""
        self._batch.reset()
        self._cameras: dict[int, int] = {}
        self._last_slots: list[int] = []
        self._mseen[:] = bytes(len(self._mseen))
        self._set_order()
        for name in _HOST_COUNTERS:
            setattr(self, name, 0)

    def __getattr__(self, name: str) -> int:
        """The batch tracker's counters of this field, as ints."""
        if name in _COUNTERS:
            return int(getattr(self._batch, name)[0])
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def backend(self) -> str:
        """The batch tracker's backend in use."""
        return self._batch.backend

    def _set_order(self) -> None:
        """The slots ever seen (blue then yellow, each by id) and their ids and teams."""
        order = np.flatnonzero(self._batch._robot_seen[0])
        self._order = order
        self._known = set(order.tolist())
        self._order_ids = order % self._per_team
        self._order_team = (order // self._per_team).astype(np.int8)

    # ------------------------------------------------------------------------------------
    # Updates
    # ------------------------------------------------------------------------------------

    def update(self, det: Detection) -> bool:
        """Fold one camera frame into the tracks.

        Args:
            det: the frame; frames of one camera must come in capture order.

        Returns:
            True when the frame was applied; False when it was dropped: stale (its camera's
            capture time did not advance), a bad capture time or clock jump, or an unknown
            camera (all counted).
        """
        return self._update_fields(
            det.t_capture,
            det.camera_id,
            None if det.ball_xy is None else det.ball_xy.tolist(),
            (det.blue_ids.tolist(), det.blue_xy.tolist(), det.blue_yaw.tolist()),
            (det.yellow_ids.tolist(), det.yellow_xy.tolist(), det.yellow_yaw.tolist()),
        )

    def _update_fields(
        self,
        t: float,
        camera_id: int,
        ball_xy: tuple[float, float] | None,
        blue: tuple[list[int], list[list[float]], list[float]],
        yellow: tuple[list[int], list[list[float]], list[float]],
    ) -> bool:
        """:meth:`update` on a frame given by its fields as Python values (the simulator's
        vision model hands them over without building a :class:`Detection`)."""
        cam = self._cameras.get(camera_id)
        if cam is None:
            if len(self._cameras) >= self.config.max_cameras:
                self.unknown_cameras += 1
                return False
            cam = self._cameras[camera_id] = len(self._cameras)
        self._mt[0] = float(t)
        self._mcam[0] = cam
        if ball_xy is None:
            self._mball_seen[0] = 0
        else:
            self._mball[0] = ball_xy[0]
            self._mball[1] = ball_xy[1]
            self._mball_seen[0] = 1
        seen, xy, yaw = self._mseen, self._mxy, self._myaw
        for slot in self._last_slots:
            seen[slot] = 0
        slots = []
        max_id = self.config.max_robot_id
        for offset, (ids, xys, yaws) in ((0, blue), (self._per_team, yellow)):
            for robot_id, (zx, zy), zw in zip(ids, xys, yaws, strict=True):
                if not 0 <= robot_id <= max_id:
                    self.unknown_ids += 1
                    continue
                slot = robot_id + offset
                if seen[slot]:
                    self.duplicate_ids += 1
                    continue
                seen[slot] = 1
                xy[2 * slot] = zx
                xy[2 * slot + 1] = zy
                yaw[slot] = zw
                slots.append(slot)
        self._last_slots = slots
        before = self._frames[0]
        jumps = self._jumps[0]
        self._c_update()
        if not self._known.issuperset(slots) or self._jumps[0] != jumps:
            self._set_order()  # a new robot, or a clock jump back restarted the tracks
        return self._frames[0] != before

    def update_all(self, detections: Iterable[Detection]) -> int:
        """Apply several frames in capture-time order; returns how many were applied."""
        return sum(self.update(d) for d in sorted(detections, key=lambda d: d.t_capture))

    # ------------------------------------------------------------------------------------
    # Queries
    # ------------------------------------------------------------------------------------

    def world_arrays(self, t_now: float) -> WorldArrays:
        """Every track predicted to ``t_now``, as arrays.

        Robots that were never seen are absent; robots and ball unseen for longer than
        their timeout are present with ``visible`` False. A ball never seen is at the
        origin, not visible.
        """
        self._mt_now[0] = float(t_now)
        self._c_world()
        _, ball, ball_visible, robots, robot_visible = self._out
        order = self._order
        return WorldArrays(
            float(t_now),
            ball[0].copy(),
            bool(ball_visible[0]),
            self._order_ids.copy(),
            self._order_team.copy(),
            robots[0, order],
            robot_visible[0, order],
        )

    def world(self, t_now: float) -> WorldState:
        """The world predicted to ``t_now`` (same clock as the detections' ``t_capture``).

        Predicting to the current time compensates the vision latency; see
        :meth:`world_arrays` for what is included.
        """
        return WorldState.from_arrays(self.world_arrays(t_now))

    def ball_covariance(self) -> np.ndarray:
        """The ball's (4, 4) covariance over ``(x, y, vx, vy)`` at its state time."""
        b = self._batch
        a, bb, c = float(b._ba[0]), float(b._bb[0]), float(b._bc[0])
        return np.array(((a, 0, bb, 0), (0, a, 0, bb), (bb, 0, c, 0), (0, bb, 0, c)), dtype=float)

    def robot_covariance(self, team: str, robot_id: int) -> np.ndarray:
        """A robot's (6, 6) covariance over ``(x, y, yaw, vx, vy, omega)`` at its state time.

        Raises:
            KeyError: the robot has never been seen.
        """
        slot = (YELLOW if team == "yellow" else BLUE) * self._per_team + robot_id
        if not 0 <= robot_id <= self.config.max_robot_id or slot not in self._known:
            raise KeyError(f"no track for {team} robot {robot_id}")
        a, aw, b, bw, c, cw = self._batch._robot[6:12, 0, slot].tolist()
        cov = np.zeros((6, 6))
        for axis, (va, vb, vc) in enumerate(((a, b, c), (a, b, c), (aw, bw, cw))):
            cov[axis, axis] = va
            cov[axis, axis + 3] = cov[axis + 3, axis] = vb
            cov[axis + 3, axis + 3] = vc
        return cov
