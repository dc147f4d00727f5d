"""World-state vocabulary of the host: what the tracker writes and observations read.

Units inside the host are SI throughout: metres, radians, seconds (m/s, rad/s for rates).
Millimetres exist only on the SSL-Vision wire and are converted in :mod:`host.vision_io`.
Field coordinates are SSL-Vision's: origin at the field centre, x along the field length,
y along its width, yaw counter-clockwise from +x, wrapped to [-pi, pi).

Two forms of the world are offered:

* :class:`WorldState` with :class:`BallState` and lists of :class:`RobotState`, for code that
  reads one robot at a time (skills, logging);
* :class:`WorldArrays`, its array form (``WorldState.arrays``), for observation builders that
  want whole columns at once.

:class:`Detection` is one camera frame in SI units, as the protobuf decoder
(:func:`host.vision_io.wrapper_to_detection`) produces it and the host's tracker consumes
it; the simulator's vision model (:class:`envs.vision_batch.BatchVision`) hands the same
content, as arrays over K fields, straight to the batched tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Team = Literal["blue", "yellow"]
"""Team colour as SSL-Vision names it."""

BLUE = 0
"""Integer code of the blue team in array forms (:attr:`WorldArrays.robot_team`)."""
YELLOW = 1
"""Integer code of the yellow team in array forms."""
TEAMS: tuple[Team, Team] = ("blue", "yellow")
"""Team names indexed by their integer code."""

ROBOT_COLUMNS = ("x", "y", "yaw", "vx", "vy", "omega")
"""Columns of :attr:`WorldArrays.robots`."""
BALL_COLUMNS = ("x", "y", "z", "vx", "vy", "vz")
"""Entries of :attr:`WorldArrays.ball`."""


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(angles: np.ndarray) -> np.ndarray:
    """Wrap an array of angles in radians to [-pi, pi) (a new array)."""
    return np.mod(angles + np.pi, 2.0 * np.pi) - np.pi


def _as_float_vector(value: object, name: str, sizes: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] not in sizes:
        raise ValueError(f"{name} must have shape {' or '.join(f'({n},)' for n in sizes)}")
    return arr


@dataclass(slots=True)
class BallState:
    """The ball.

    Attributes:
        pos: position in m, shape (2,) on the ground plane or (3,) with height z.
        vel: velocity in m/s, same shape as ``pos``.
        visible: False when the tracker has not seen the ball for longer than its timeout
            (``pos`` is then the last prediction).
    """

    pos: np.ndarray
    vel: np.ndarray
    visible: bool = True

    def __post_init__(self) -> None:
        self.pos = _as_float_vector(self.pos, "BallState.pos", (2, 3))
        self.vel = _as_float_vector(self.vel, "BallState.vel", (2, 3))
        if self.vel.shape != self.pos.shape:
            raise ValueError("BallState.vel must have the same shape as BallState.pos")


@dataclass(slots=True)
class RobotState:
    """One robot.

    Attributes:
        id: robot id (0..15 with the standard SSL-Vision patterns).
        team: ``"blue"`` or ``"yellow"``.
        pos: position in m, shape (2,).
        yaw: heading in rad, counter-clockwise from +x, in [-pi, pi).
        vel: velocity in m/s in field coordinates, shape (2,).
        omega: yaw rate in rad/s.
        visible: False when the tracker has not seen the robot for longer than its timeout.
    """

    id: int
    team: Team
    pos: np.ndarray
    yaw: float
    vel: np.ndarray
    omega: float
    visible: bool = True

    def __post_init__(self) -> None:
        if self.team not in TEAMS:
            raise ValueError(f"RobotState.team must be 'blue' or 'yellow', got {self.team!r}")
        self.pos = _as_float_vector(self.pos, "RobotState.pos", (2,))
        self.vel = _as_float_vector(self.vel, "RobotState.vel", (2,))


@dataclass(frozen=True, eq=False)
class WorldArrays:
    """The world as arrays; robots of both teams stacked, blue first, each team by id.

    Attributes:
        t: time of the estimate in s.
        ball: (6,) ``x, y, z, vx, vy, vz`` (z and vz are 0 for a ground-plane ball).
        ball_visible: whether the ball counts as seen.
        robot_ids: (n,) int64 ids.
        robot_team: (n,) int8, :data:`BLUE` or :data:`YELLOW`.
        robots: (n, 6) float64 columns :data:`ROBOT_COLUMNS`.
        robot_visible: (n,) bool.
    """

    t: float
    ball: np.ndarray
    ball_visible: bool
    robot_ids: np.ndarray
    robot_team: np.ndarray
    robots: np.ndarray
    robot_visible: np.ndarray

    def team_mask(self, team: Team) -> np.ndarray:
        """Boolean mask of the rows that belong to ``team``."""
        return self.robot_team == TEAMS.index(team)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WorldArrays):
            return NotImplemented
        return (
            self.t == other.t
            and self.ball_visible == other.ball_visible
            and np.array_equal(self.ball, other.ball)
            and np.array_equal(self.robot_ids, other.robot_ids)
            and np.array_equal(self.robot_team, other.robot_team)
            and np.array_equal(self.robots, other.robots)
            and np.array_equal(self.robot_visible, other.robot_visible)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass
class BatchWorldArrays:
    """:class:`WorldArrays` of ``K`` fields at once (a batched core's fields); every field
    holds the same robots in the same rows (blue first, each team by id).

    Attributes:
        t: (K,) time of each field's estimate in s.
        ball: (K, 6) ``x, y, z, vx, vy, vz`` per field.
        ball_visible: (K,) bool.
        robot_ids: (n,) int64 ids, shared by the fields.
        robot_team: (n,) int8 team codes, shared by the fields.
        robots: (K, n, 6) float64 columns :data:`ROBOT_COLUMNS`.
        robot_visible: (K, n) bool; a robot never seen is a row of zeros, not visible.
    """

    t: np.ndarray
    ball: np.ndarray
    ball_visible: np.ndarray
    robot_ids: np.ndarray
    robot_team: np.ndarray
    robots: np.ndarray
    robot_visible: np.ndarray

    @property
    def n_fields(self) -> int:
        return int(self.ball.shape[0])

    def field(self, k: int) -> WorldArrays:
        """Field ``k`` as a :class:`WorldArrays` (copies)."""
        return WorldArrays(
            t=float(self.t[k]),
            ball=self.ball[k].copy(),
            ball_visible=bool(self.ball_visible[k]),
            robot_ids=self.robot_ids.copy(),
            robot_team=self.robot_team.copy(),
            robots=self.robots[k].copy(),
            robot_visible=self.robot_visible[k].copy(),
        )


@dataclass
class WorldState:
    """The host's picture of the field at time ``t``.

    Treat it as a snapshot: :attr:`arrays` is computed once and cached, so mutating the
    lists afterwards does not update it.

    Attributes:
        t: time of the estimate in s (the clock of the detections' ``t_capture``).
        ball: the ball.
        blue: blue robots, sorted by id.
        yellow: yellow robots, sorted by id.
    """

    t: float
    ball: BallState
    blue: list[RobotState] = field(default_factory=list)
    yellow: list[RobotState] = field(default_factory=list)
    _arrays: WorldArrays | None = field(default=None, repr=False, compare=False)

    def team(self, team: Team) -> list[RobotState]:
        """The robots of ``team``."""
        if team == "blue":
            return self.blue
        if team == "yellow":
            return self.yellow
        raise ValueError(f"team must be 'blue' or 'yellow', got {team!r}")

    def robot(self, team: Team, robot_id: int) -> RobotState | None:
        """The robot ``robot_id`` of ``team``, or None if the world does not hold it."""
        for robot in self.team(team):
            if robot.id == robot_id:
                return robot
        return None

    @property
    def arrays(self) -> WorldArrays:
        """The array form (cached)."""
        if self._arrays is None:
            self._arrays = self._build_arrays()
        return self._arrays

    def _build_arrays(self) -> WorldArrays:
        ball = np.zeros(6)
        n = self.ball.pos.shape[0]
        ball[:n] = self.ball.pos
        ball[3 : 3 + n] = self.ball.vel
        robots = self.blue + self.yellow
        rows = np.array(
            [(r.pos[0], r.pos[1], r.yaw, r.vel[0], r.vel[1], r.omega) for r in robots],
            dtype=np.float64,
        ).reshape(len(robots), 6)
        return WorldArrays(
            t=self.t,
            ball=ball,
            ball_visible=self.ball.visible,
            robot_ids=np.array([r.id for r in robots], dtype=np.int64),
            robot_team=np.array([TEAMS.index(r.team) for r in robots], dtype=np.int8),
            robots=rows,
            robot_visible=np.array([r.visible for r in robots], dtype=bool),
        )

    @classmethod
    def from_arrays(cls, arrays: WorldArrays, ball_dims: int = 2) -> WorldState:
        """Build a world from its array form (which it then caches as :attr:`arrays`).

        Args:
            arrays: the array form.
            ball_dims: 2 for a ground-plane :class:`BallState`, 3 to keep z and vz.
        """
        if ball_dims not in (2, 3):
            raise ValueError("ball_dims must be 2 or 3")
        ball = BallState(
            pos=arrays.ball[:ball_dims].copy(),
            vel=arrays.ball[3 : 3 + ball_dims].copy(),
            visible=bool(arrays.ball_visible),
        )
        blue: list[RobotState] = []
        yellow: list[RobotState] = []
        rows = arrays.robots
        # One copy per column block; each robot gets views of those (not of ``arrays``).
        pos = rows[:, 0:2].copy()
        vel = rows[:, 3:5].copy()
        for i, (rid, team, vis, yaw, omega) in enumerate(
            zip(
                arrays.robot_ids.tolist(),
                arrays.robot_team.tolist(),
                arrays.robot_visible.tolist(),
                rows[:, 2].tolist(),
                rows[:, 5].tolist(),
                strict=True,
            )
        ):
            robot = RobotState(rid, TEAMS[team], pos[i], yaw, vel[i], omega, vis)
            (blue if team == BLUE else yellow).append(robot)
        return cls(t=float(arrays.t), ball=ball, blue=blue, yellow=yellow, _arrays=arrays)


_EMPTY_IDS = np.zeros(0, dtype=np.int64)
_EMPTY_XY = np.zeros((0, 2), dtype=np.float64)
_EMPTY_YAW = np.zeros(0, dtype=np.float64)


def _ids(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.int64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional")
    return arr


@dataclass(eq=False)
class Detection:
    """One camera frame in SI units: what SSL-Vision (or the simulator) saw at ``t_capture``.

    Attributes:
        t_capture: capture time of the image in s (the sender's clock).
        t_sent: time the frame left the vision processor in s (same clock).
        ball_xy: (2,) ball position in m, or None when no ball was detected. When a frame
            holds several ball candidates the decoder keeps the most confident one.
        blue_ids: (nb,) int64 ids of the blue robots.
        blue_xy: (nb, 2) their positions in m.
        blue_yaw: (nb,) their headings in rad; NaN where the pattern gave no orientation.
        yellow_ids, yellow_xy, yellow_yaw: the same for the yellow team.
        camera_id: the camera that took the image.
        frame_number: that camera's frame counter.
        t_received: host time the frame arrived (not on the wire; None when unknown). Not
            part of equality.
    """

    t_capture: float
    t_sent: float
    ball_xy: np.ndarray | None = None
    blue_ids: np.ndarray = field(default_factory=lambda: _EMPTY_IDS)
    blue_xy: np.ndarray = field(default_factory=lambda: _EMPTY_XY)
    blue_yaw: np.ndarray = field(default_factory=lambda: _EMPTY_YAW)
    yellow_ids: np.ndarray = field(default_factory=lambda: _EMPTY_IDS)
    yellow_xy: np.ndarray = field(default_factory=lambda: _EMPTY_XY)
    yellow_yaw: np.ndarray = field(default_factory=lambda: _EMPTY_YAW)
    camera_id: int = 0
    frame_number: int = 0
    t_received: float | None = None

    def __post_init__(self) -> None:
        if self.ball_xy is not None:
            self.ball_xy = _as_float_vector(self.ball_xy, "Detection.ball_xy", (2,))
        for team in TEAMS:
            ids = _ids(getattr(self, f"{team}_ids"), f"Detection.{team}_ids")
            xy = np.asarray(getattr(self, f"{team}_xy"), dtype=np.float64).reshape(-1, 2)
            yaw = np.asarray(getattr(self, f"{team}_yaw"), dtype=np.float64).reshape(-1)
            if not (ids.shape[0] == xy.shape[0] == yaw.shape[0]):
                raise ValueError(
                    f"Detection.{team}_ids, _xy and _yaw disagree in length "
                    f"({ids.shape[0]}, {xy.shape[0]}, {yaw.shape[0]})"
                )
            setattr(self, f"{team}_ids", ids)
            setattr(self, f"{team}_xy", xy)
            setattr(self, f"{team}_yaw", yaw)

    def ids(self, team: Team) -> np.ndarray:
        """Robot ids of ``team``."""
        return self.blue_ids if team == "blue" else self.yellow_ids

    def xy(self, team: Team) -> np.ndarray:
        """Robot positions of ``team`` in m, (n, 2)."""
        return self.blue_xy if team == "blue" else self.yellow_xy

    def yaw(self, team: Team) -> np.ndarray:
        """Robot headings of ``team`` in rad, (n,)."""
        return self.blue_yaw if team == "blue" else self.yellow_yaw

    @property
    def n_robots(self) -> int:
        """Number of robot detections, both teams."""
        return int(self.blue_ids.shape[0] + self.yellow_ids.shape[0])

    def __eq__(self, other: object) -> bool:
        """Exact equality of every wire-visible field (NaN equals NaN)."""
        if not isinstance(other, Detection):
            return NotImplemented
        if (self.ball_xy is None) != (other.ball_xy is None):
            return False
        if self.ball_xy is not None and not np.array_equal(self.ball_xy, other.ball_xy):
            return False
        return (
            self.t_capture == other.t_capture
            and self.t_sent == other.t_sent
            and self.camera_id == other.camera_id
            and self.frame_number == other.frame_number
            and np.array_equal(self.blue_ids, other.blue_ids)
            and np.array_equal(self.blue_xy, other.blue_xy)
            and np.array_equal(self.blue_yaw, other.blue_yaw, equal_nan=True)
            and np.array_equal(self.yellow_ids, other.yellow_ids)
            and np.array_equal(self.yellow_xy, other.yellow_xy)
            and np.array_equal(self.yellow_yaw, other.yellow_yaw, equal_nan=True)
        )

    __hash__ = None  # type: ignore[assignment]
