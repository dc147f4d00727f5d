"""Path planning: ERRT (Bruce & Veloso 2002) and a trapezoidal path follower.

The paper's section 5 says RoboDragons "have used the rapid random tree algorithm, RRT, for
path planning [4]"; reference [4] is J. Bruce and M. Veloso, "Real-Time Randomized Path
Planning for Robot Navigation", IROS 2002, which introduces *ERRT* (execution-extended
RRT). ERRT is an RRT in the plane whose ``ChooseTarget`` picks

* the goal with probability ``goal_bias`` (goal bias),
* a random entry of a *waypoint cache* with probability ``waypoint_bias``: the cache keeps
  the tree nodes of earlier successful paths, so that a planner called again every frame in
  a slowly changing world finds nearly the same path again (plan reuse),
* else a uniform random point (ours: first from a box around start and goal, widened to
  the whole bounds once half the budget is spent, which keeps detours around a nearby
  obstacle short; ``sample_margin_m=None`` samples the whole bounds as the paper does),

extends the nearest tree node one ``step_m`` towards it and keeps the new node if the
segment is collision free. Each new node also tries the straight segment to the goal; the
plan stops when that is clear. The path is then smoothed: greedy shortcutting (jump to the
farthest waypoint a straight, collision-free segment reaches), then ``smoothing_passes``
rounds of splitting the segments and shortcutting again, which pulls the corners in to the
obstacles. The probabilities, step and cache size are configurable (:class:`ERRTConfig`);
the defaults are ours.

Obstacles are circles ``(x, y, radius)`` in the configuration space of the robot's centre
(the obstacle's own radius plus the robot's, plus a clearance; see
:func:`world_obstacles`), and the robot must stay inside rectangular ``bounds``. An obstacle
that already contains the start is shrunk to just inside the start's distance from its
centre (:func:`shrink_at`), so that a robot that stands too close may move away but not
deeper in. Nearest neighbours are found by brute force over the tree: trees have at most a
few hundred nodes here, for which a kd-tree does not pay; segment tests run on Python floats
(faster than NumPy for a dozen obstacles). Measured on this machine with ten robot-sized
obstacles and 5 m queries: about 1 ms per plan (median), 3-4 ms at the 95th percentile;
the throw-in's plans around the ball take 0.4 ms. Randomness comes only from the
:class:`numpy.random.Generator` given to :class:`ERRT`: the same seed and the same queries
give the same plans.

:func:`~classical.path_follow.go_to` and :class:`~classical.path_follow.PathFollower`
(:mod:`classical.path_follow`) turn a point or a waypoint list into a field-frame velocity
under the trapezoidal limits of :class:`~firmware_model.config.LimitsConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from classical.field import BallConfig, FieldConfig
from classical.world_state import WorldArrays
from firmware_model.config import RobotConfig

__all__ = [
    "ERRT",
    "ERRTConfig",
    "Plan",
    "field_bounds",
    "path_length",
    "path_is_clear",
    "segment_is_clear",
    "shrink_at",
    "world_obstacles",
]

Bounds = tuple[float, float, float, float]
"""``(x_min, y_min, x_max, y_max)`` of the region the robot's centre must stay in."""


# ----------------------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------------------


def _as_obstacles(obstacles: ArrayLike | None) -> NDArray[np.float64]:
    if obstacles is None:
        return np.zeros((0, 3))
    obs = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(obs)) or np.any(obs[:, 2] < 0.0):
        raise ValueError("obstacles must be finite (x, y, radius) rows with radius >= 0")
    return obs


def segment_is_clear(
    a: ArrayLike, b: ArrayLike, obstacles: ArrayLike, bounds: Bounds | None = None
) -> bool:
    """Whether the straight segment ``a``-``b`` stays out of every circular obstacle.

    A segment touching an obstacle's boundary counts as clear; one that enters its interior
    does not. With ``bounds``, both ends must lie inside the rectangle (the rectangle is
    convex, so the whole segment then does).

    Args:
        a: (2,) start of the segment, m.
        b: (2,) end of the segment, m.
        obstacles: (k, 3) rows ``x, y, radius``.
        bounds: optional ``(x_min, y_min, x_max, y_max)``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if bounds is not None and not (_inside(a, bounds) and _inside(b, bounds)):
        return False
    obs = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3).tolist()
    return _clear(float(a[0]), float(a[1]), float(b[0]), float(b[1]), obs)


def _inside(p: NDArray[np.float64], bounds: Bounds) -> bool:
    return bool(bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3])


def _clear(ax: float, ay: float, bx: float, by: float, obs: list[list[float]]) -> bool:
    """Segment-circle test against every obstacle (no bounds).

    Plain Python over a list of ``[x, y, radius]``: for the dozen obstacles of an SSL field
    this is about four times faster than the vectorised NumPy form.
    """
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    inv = 1.0 / len2 if len2 > 0.0 else 0.0
    for ox, oy, r in obs:
        cx, cy = ox - ax, oy - ay
        t = (cx * dx + cy * dy) * inv
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        ex, ey = cx - t * dx, cy - t * dy
        if ex * ex + ey * ey < r * r:
            return False
    return True


def shrink_at(
    point: ArrayLike, obstacles: ArrayLike | None, margin_m: float = 1e-3
) -> NDArray[np.float64]:
    """A copy of ``obstacles`` in which every circle that contains ``point`` is shrunk to
    ``margin_m`` less than the point's distance from its centre (a robot standing too close
    may move away, not deeper in)."""
    obs = _as_obstacles(obstacles).copy()
    if obs.shape[0]:
        p = np.asarray(point, dtype=np.float64).reshape(2)
        d = np.hypot(obs[:, 0] - p[0], obs[:, 1] - p[1])
        inside = d < obs[:, 2]
        obs[inside, 2] = np.maximum(0.0, d[inside] - margin_m)
    return obs


def path_is_clear(path: ArrayLike, obstacles: ArrayLike, bounds: Bounds | None = None) -> bool:
    """Whether every segment of a waypoint path is clear (:func:`segment_is_clear`)."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    return all(segment_is_clear(pts[i], pts[i + 1], obstacles, bounds) for i in range(len(pts) - 1))


def path_length(path: ArrayLike) -> float:
    """Length of a polyline, m."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0


def field_bounds(
    field_config: FieldConfig | None = None, robot: RobotConfig | None = None, margin_m: float = 0.0
) -> Bounds:
    """The region a robot's centre may occupy: inside the outer walls, one robot radius (plus
    ``margin_m``) away from them. Robots may leave the field lines (a throw-in kicker often
    stands outside the touch line), not the walls."""
    f = field_config or FieldConfig()
    g = (robot or RobotConfig()).geometry
    mx = f.wall_inner_x_m - g.radius_m - margin_m
    my = f.wall_inner_y_m - g.radius_m - margin_m
    return (-mx, -my, mx, my)


def world_obstacles(
    world: WorldArrays,
    row: int,
    *,
    robot: RobotConfig | None = None,
    ball: BallConfig | None = None,
    avoid_ball: bool = False,
    robot_clearance_m: float = 0.05,
    ball_clearance_m: float = 0.02,
) -> NDArray[np.float64]:
    """Circular configuration-space obstacles for robot ``row`` from the tracker's world.

    Every other visible robot becomes a circle of radius ``2 * robot_radius +
    robot_clearance_m`` (both robots' hulls); with ``avoid_ball`` the ball becomes one of
    ``robot_radius + ball_radius + ball_clearance_m``.

    Returns:
        (k, 3) rows ``x, y, radius``.
    """
    g = (robot or RobotConfig()).geometry
    rows = [
        (world.robots[i, 0], world.robots[i, 1], 2.0 * g.radius_m + robot_clearance_m)
        for i in range(world.robots.shape[0])
        if i != row and bool(world.robot_visible[i])
    ]
    if avoid_ball:
        b = ball or BallConfig()
        rows.append((world.ball[0], world.ball[1], g.radius_m + b.radius_m + ball_clearance_m))
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


# ----------------------------------------------------------------------------------------
# ERRT
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ERRTConfig:
    """ERRT parameters (Bruce & Veloso 2002; values chosen).

    Attributes:
        step_m: extension step of the tree.
        goal_bias: probability that ``ChooseTarget`` returns the goal.
        waypoint_bias: probability that it returns a random waypoint-cache entry (when the
            cache holds any); the remaining probability samples the bounds uniformly.
        cache_size: waypoints kept in the cache; a full cache replaces a random entry.
        max_nodes: tree size limit; when reached without connecting the goal the plan goes
            to the node nearest the goal (``Plan.success`` False).
        max_iterations: target draws per plan (failed extensions included).
        smooth: shortcut the path after planning.
        smoothing_passes: after the first shortcutting, this many rounds of "split every
            segment to at most half a step, shortcut again", which pulls the corners of a
            detour in to the obstacles.
        sample_margin_m: uniform samples first come from the box around start and goal
            widened by this much (cut to the bounds), and from the whole bounds once half
            the node or iteration budget is spent; None samples the whole bounds from the
            start, as Bruce and Veloso do. A local box keeps detours around a nearby
            obstacle short.
        start_escape_m: an obstacle that contains the start is shrunk to this much less than
            the start's distance from its centre.
    """

    step_m: float = 0.15
    goal_bias: float = 0.1
    waypoint_bias: float = 0.6
    cache_size: int = 64
    max_nodes: int = 400
    max_iterations: int = 1500
    smooth: bool = True
    smoothing_passes: int = 2
    sample_margin_m: float | None = 1.0
    start_escape_m: float = 1e-3

    def __post_init__(self) -> None:
        if not self.step_m > 0.0:
            raise ValueError(f"ERRTConfig.step_m must be > 0, got {self.step_m}")
        if not (0.0 <= self.goal_bias and 0.0 <= self.waypoint_bias):
            raise ValueError("ERRTConfig biases must be >= 0")
        if self.goal_bias + self.waypoint_bias > 1.0:
            raise ValueError("ERRTConfig.goal_bias + waypoint_bias must be <= 1")
        if self.cache_size < 0 or self.max_nodes < 2 or self.max_iterations < 1:
            raise ValueError("ERRTConfig sizes must be cache_size >= 0, max_nodes >= 2")


@dataclass(frozen=True)
class Plan:
    """One ERRT answer.

    Attributes:
        waypoints: (m, 2) path from the start (first row) to the goal or, when
            ``success`` is False, to the tree node nearest the goal.
        success: the goal was connected.
        iterations: targets drawn (0 when the straight line was clear).
        nodes: tree size when the planner stopped.
        cache_draws: iterations whose target came from the waypoint cache.
    """

    waypoints: NDArray[np.float64]
    success: bool
    iterations: int
    nodes: int
    cache_draws: int

    @property
    def length(self) -> float:
        """Path length, m."""
        return path_length(self.waypoints)


@dataclass
class ERRT:
    """Execution-extended RRT with a waypoint cache (Bruce & Veloso 2002).

    One instance per robot: it keeps the waypoint cache between calls of :meth:`plan`.

    Attributes:
        rng: the only source of randomness.
        config: planner parameters.
    """

    rng: np.random.Generator
    config: ERRTConfig = field(default_factory=ERRTConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.rng, np.random.Generator):
            raise TypeError("ERRT.rng must be a numpy.random.Generator")
        self._cache = np.zeros((self.config.cache_size, 2))
        self._cache_n = 0
        n = self.config.max_nodes
        self._nodes = np.zeros((n, 2))
        self._parent = np.zeros(n, dtype=np.int64)

    @property
    def cache(self) -> NDArray[np.float64]:
        """(k, 2) copy of the waypoint cache."""
        return self._cache[: self._cache_n].copy()

    def clear_cache(self) -> None:
        """Forget every cached waypoint."""
        self._cache_n = 0

    def plan(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        obstacles: ArrayLike | None = None,
        bounds: Bounds | None = None,
    ) -> Plan:
        """Plan a collision-free polyline from ``start`` to ``goal``.

        Args:
            start: (2,) robot centre, m.
            goal: (2,) goal of the robot centre, m.
            obstacles: (k, 3) circles ``x, y, radius`` in configuration space.
            bounds: ``(x_min, y_min, x_max, y_max)``; None: unbounded. A start outside the
                bounds widens them to include it.

        Returns:
            The :class:`Plan`; the cache is updated with its waypoints when it succeeded.
        """
        cfg = self.config
        s = np.asarray(start, dtype=np.float64).reshape(2)
        g = np.asarray(goal, dtype=np.float64).reshape(2)
        ol = shrink_at(s, obstacles, cfg.start_escape_m).tolist()
        sx, sy, gx, gy = float(s[0]), float(s[1]), float(g[0]), float(g[1])
        if bounds is not None:
            bounds = (
                min(bounds[0], s[0]),
                min(bounds[1], s[1]),
                max(bounds[2], s[0]),
                max(bounds[3], s[1]),
            )
        goal_ok = bounds is None or _inside(g, bounds)
        if goal_ok and _clear(sx, sy, gx, gy, ol):
            path = np.vstack([s, g])
            self._remember(path)
            return Plan(path, True, 0, 1, 0)

        lo, hi, wide_lo, wide_hi = self._regions(s, g, bounds)
        n, goal_node, it, cache_draws = self._grow(
            s, g, ol, bounds, goal_ok, lo, hi, wide_lo, wide_hi
        )
        path, success = self._path(n, goal_node, g, ol)
        return Plan(path, success, it, n, cache_draws)

    def _regions(
        self, s: NDArray[np.float64], g: NDArray[np.float64], bounds: Bounds | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(lo, hi, wide_lo, wide_hi)``: the sampling region is the whole bounds (or,
        unbounded, the start-goal box widened by 2 m); with ``sample_margin_m`` first a
        local box, widened to that region once half the node or iteration budget is spent
        without reaching the goal."""
        cfg = self.config
        if bounds is None:
            wide_lo, wide_hi = np.minimum(s, g) - 2.0, np.maximum(s, g) + 2.0
        else:
            wide_lo, wide_hi = np.array(bounds[:2]), np.array(bounds[2:])
        if cfg.sample_margin_m is None:
            lo, hi = wide_lo, wide_hi
        else:
            lo = np.maximum(np.minimum(s, g) - cfg.sample_margin_m, wide_lo)
            hi = np.minimum(np.maximum(s, g) + cfg.sample_margin_m, wide_hi)
        return lo, hi, wide_lo, wide_hi

    def _grow(
        self,
        s: NDArray[np.float64],
        g: NDArray[np.float64],
        ol: list[list[float]],
        bounds: Bounds | None,
        goal_ok: bool,
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
        wide_lo: NDArray[np.float64],
        wide_hi: NDArray[np.float64],
    ) -> tuple[int, int, int, int]:
        """Grow the tree from ``s`` until a node sees the goal or the budget is spent:
        ``(nodes, goal node or -1, iterations, cache draws)``."""
        cfg = self.config
        gx, gy = float(g[0]), float(g[1])
        local = cfg.sample_margin_m is not None
        nodes, parent = self._nodes, self._parent
        nodes[0] = s
        parent[0] = -1
        n = 1
        step = cfg.step_m
        n_iter = cfg.max_iterations
        # (choice, x, y, cache index) drawn in blocks: fewer generator calls, same stream
        block = 64
        draws: list[list[float]] = []
        cache_n = self._cache_n
        cache = self._cache[:cache_n].tolist()
        p_goal = cfg.goal_bias
        p_way = p_goal + (cfg.waypoint_bias if cache_n else 0.0)
        lox, loy = float(lo[0]), float(lo[1])
        spx, spy = float(hi[0] - lo[0]), float(hi[1] - lo[1])
        goal_node = -1
        cache_draws = 0
        it = 0
        for it in range(1, n_iter + 1):
            if local and (2 * n >= cfg.max_nodes or 2 * it >= n_iter):
                local = False
                lox, loy = float(wide_lo[0]), float(wide_lo[1])
                spx, spy = float(wide_hi[0] - wide_lo[0]), float(wide_hi[1] - wide_lo[1])
            if (it - 1) % block == 0:
                draws = self.rng.random((block, 4)).tolist()
            c, ux, uy, w = draws[(it - 1) % block]
            if c < p_goal:
                tx, ty = gx, gy
            elif c < p_way:
                tx, ty = cache[min(int(w * cache_n), cache_n - 1)]
                cache_draws += 1
            else:
                tx, ty = lox + ux * spx, loy + uy * spy
            dxs = nodes[:n, 0] - tx
            dys = nodes[:n, 1] - ty
            near = int(np.argmin(dxs * dxs + dys * dys))
            nx, ny = float(nodes[near, 0]), float(nodes[near, 1])
            ex, ey = tx - nx, ty - ny
            dist = math.hypot(ex, ey)
            if dist < 1e-9:
                continue
            if dist > step:
                ex, ey = ex * step / dist, ey * step / dist
            qx, qy = nx + ex, ny + ey
            if bounds is not None and not (
                bounds[0] <= qx <= bounds[2] and bounds[1] <= qy <= bounds[3]
            ):
                continue
            if not _clear(nx, ny, qx, qy, ol):
                continue
            nodes[n] = (qx, qy)
            parent[n] = near
            n += 1
            if goal_ok and _clear(qx, qy, gx, gy, ol):
                if n < cfg.max_nodes:
                    nodes[n] = g
                    parent[n] = n - 1
                    n += 1
                    goal_node = n - 1
                else:
                    goal_node = n - 1  # the last node connects; the goal is appended below
                break
            if n >= cfg.max_nodes:
                break
        return n, goal_node, it, cache_draws

    def _path(
        self, n: int, goal_node: int, g: NDArray[np.float64], ol: list[list[float]]
    ) -> tuple[NDArray[np.float64], bool]:
        """The tree's path to the goal node (or to the node nearest the goal), cached when
        it reaches the goal, then smoothed: ``(path, success)``."""
        cfg = self.config
        nodes, parent = self._nodes, self._parent
        success = goal_node >= 0
        if success:
            end = goal_node
        else:
            d2 = np.sum((nodes[:n] - g) ** 2, axis=1)
            end = int(np.argmin(d2))
        chain = []
        i = end
        while i >= 0:
            chain.append(nodes[i].copy())
            i = int(parent[i])
        path = np.array(chain[::-1])
        if success and not np.allclose(path[-1], g):
            path = np.vstack([path, g])
        if success:
            # cache the tree's own path nodes: they lie in free space a step apart, which
            # makes them good targets; the smoothed corners graze the obstacles and an
            # extension towards them from a slightly different start is often blocked
            self._remember(path)
        if cfg.smooth:
            path = _shortcut(path, ol)
            for _ in range(cfg.smoothing_passes):
                path = _shortcut(_densify(path, 0.5 * cfg.step_m), ol, forward=True)
        return path, success

    def _remember(self, path: NDArray[np.float64]) -> None:
        """Put a successful path's nodes (its start excluded) into the cache."""
        size = self.config.cache_size
        if size == 0:
            return
        for p in path[1:]:
            if self._cache_n < size:
                self._cache[self._cache_n] = p
                self._cache_n += 1
            else:
                self._cache[int(self.rng.integers(size))] = p


def _densify(path: NDArray[np.float64], max_len: float) -> NDArray[np.float64]:
    """Split every segment into pieces of at most ``max_len``."""
    pts = path.tolist()
    out = [pts[0]]
    for (ax, ay), (bx, by) in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, math.ceil(math.hypot(bx - ax, by - ay) / max_len))
        for k in range(1, n + 1):
            f = k / n
            out.append([ax + (bx - ax) * f, ay + (by - ay) * f])
    return np.array(out)


def _shortcut(
    path: NDArray[np.float64], obs: list[list[float]], forward: bool = False
) -> NDArray[np.float64]:
    """Greedy shortcutting: from each kept waypoint jump to the farthest one in sight.

    With ``forward`` the search walks ahead from the waypoint and stops at the first one
    out of sight (linear in the path length, for densified paths); otherwise it searches
    back from the goal (quadratic, for the few waypoints of a raw tree path).
    """
    if len(path) <= 2:
        return path
    pts = path.tolist()
    out = [pts[0]]
    i = 0
    last = len(pts) - 1
    while i < last:
        if forward:
            j = i + 1
            while j < last and _clear(*pts[i], *pts[j + 1], obs):
                j += 1
        else:
            j = last
            while j > i + 1 and not _clear(*pts[i], *pts[j], obs):
                j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)
