"""Egocentric observations built from the tracker's world state.

The simulator's envs and the host's policy runtime both call :func:`build_observations`, so
a policy sees on the robot exactly what it saw in training: the tracker's estimate (never the
simulator's ground truth), in the robot's own frame.

Frames. Every robot observes in its *attack frame* — field coordinates rotated so that its
team attacks +x (blue attacks +x as given; yellow's frame is rotated by pi) — and relative
quantities in its *ego frame* (x to its front, y to its left). The observation of a robot is
therefore the same whichever side its team plays on.

Blocks, concatenated in this order (sizes for ``n_team`` teammates, ``n_opp`` opponents,
``prior`` present or not):

==============  ====================  ======================================================
block           size                  entries
==============  ====================  ======================================================
self            7                     x, y (attack frame, / half length, / half width),
                                      cos yaw, sin yaw (attack frame), vx, vy (ego, / 4 m/s),
                                      omega (/ 4 pi rad/s)
ball            7                     dx, dy (ego, / 4.5 m), distance (/ 4.5 m), vx, vy (ego,
                                      ground velocity / 4 m/s), z (/ 0.5 m), visible
target          3                     dx, dy, distance (ego, / 4.5 m) of the task's target
opponent_goal   2                     dx, dy (ego, / 4.5 m) of the centre of the goal attacked
own_goal        2                     dx, dy (ego, / 4.5 m) of the centre of the own goal
teammate_i      7 each, n_team        dx, dy (ego, / 4.5 m), vx, vy (relative, ego, / 4 m/s),
                                      cos, sin of the relative heading, visible
opponent_i      7 each, n_opp         as teammate_i
prior           6 (if a prior)        the prior's command as a normalised action
                                      (:mod:`host.action`)
==============  ====================  ======================================================

Absent or invisible robots are zeros with visible = 0. Teammates and opponents are ordered
by their index in the world (never re-sorted by distance), so ``teammate_0`` is always the
same robot.

:func:`build_observations_batch` builds the same observations for ``K`` fields of one layout
at once (a batched core's fields), equal to :func:`build_observations` field by field; it
runs in C (``csrc/observation_batch.c``, loaded by :mod:`host._native`) where that
compiles and in NumPy otherwise (``backend=``, :func:`batch_backend`).

Mirroring the field across its long axis (y -> -y, yaw -> -yaw) flips the sign of exactly
the entries :attr:`ObservationSpec.lateral` marks; a test checks this.
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass

import numpy as np

from firmware_model._native import BACKENDS as BACKENDS  # the backends of build_observations_batch
from firmware_model._native import ProcessKernel, data_address
from host import _native
from host.action import ACTION_LATERAL, ACTION_SIZE
from host.world import BALL_COLUMNS, BLUE, ROBOT_COLUMNS, BatchWorldArrays, WorldArrays

POS_SCALE_M = 4.5
VEL_SCALE_M_S = 4.0
OMEGA_SCALE_RAD_S = 4.0 * math.pi
HEIGHT_SCALE_M = 0.5

# (name, size, lateral mask) of the fixed blocks; entries whose sign flips under y -> -y.
_SELF = ("self", (False, True, False, True, False, True, True))
_BALL = ("ball", (False, True, False, False, True, False, False))
_TARGET = ("target", (False, True, False))
_GOAL_OPP = ("opponent_goal", (False, True))
_GOAL_OWN = ("own_goal", (False, True))
_OTHER = (False, True, False, True, False, True, False)
OTHER_SIZE = len(_OTHER)
_REL_COLUMNS = [0, 3, 1, 4]  # x, vx, y, vy of the world's robot rows


@dataclass(frozen=True)
class ObservationSpec:
    """Layout of one robot's observation vector.

    Attributes:
        n_team: number of teammate slots.
        n_opp: number of opponent slots.
        prior: whether the prior's command block is present.
        half_length_m: half the field length (normalises x; locates the goals).
        half_width_m: half the field width (normalises y).
    """

    n_team: int
    n_opp: int
    prior: bool = False
    half_length_m: float = 4.5
    half_width_m: float = 3.0

    @property
    def blocks(self) -> list[tuple[str, int]]:
        """``(name, size)`` of every block, in order."""
        out = [(n, len(m)) for n, m in (_SELF, _BALL, _TARGET, _GOAL_OPP, _GOAL_OWN)]
        out += [(f"teammate_{i}", OTHER_SIZE) for i in range(self.n_team)]
        out += [(f"opponent_{i}", OTHER_SIZE) for i in range(self.n_opp)]
        if self.prior:
            out.append(("prior", ACTION_SIZE))
        return out

    @functools.cached_property
    def size(self) -> int:
        """Length of the vector (computed once per spec; the spec is frozen)."""
        return sum(size for _, size in self.blocks)

    def slices(self) -> dict[str, slice]:
        """Block name to its slice of the vector."""
        out, start = {}, 0
        for name, size in self.blocks:
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def lateral(self) -> np.ndarray:
        """Boolean mask of the entries that change sign when the field is mirrored."""
        parts = [np.array(m) for _, m in (_SELF, _BALL, _TARGET, _GOAL_OPP, _GOAL_OWN)]
        parts += [np.array(_OTHER)] * (self.n_team + self.n_opp)
        if self.prior:
            parts.append(ACTION_LATERAL)
        return np.concatenate(parts)


def _rotate(dx: np.ndarray, dy: np.ndarray, c: np.ndarray, s: np.ndarray):
    """Rotate field-frame vectors into frames with heading (c, s) = (cos, sin) of yaw."""
    return c * dx + s * dy, -s * dx + c * dy


_N_FIXED = 21  # self 7, ball 7, target 3, opponent goal 2, own goal 2
_REL_SCALE = np.array((POS_SCALE_M, VEL_SCALE_M_S))  # of (position, velocity) pairs
_SLOT_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_SLOT_CACHE_MAX = 256


def _slot_index(codes: list, agents: list[int], n_team: int, n_opp: int):
    """For each agent, the world rows of its teammate and opponent slots, ``n`` (the index
    of a zero row) for an empty opponent slot; ``(rows (k, 1), index (k, n_team + n_opp))``.

    Raises the error :func:`build_observations` documents when an agent's team does not
    have ``n_team + 1`` robots. Cached per (team column, agents, slot counts).
    """
    key = (tuple(codes), tuple(agents), n_team, n_opp)
    hit = _SLOT_CACHE.get(key)
    if hit is not None:
        return hit
    n = len(codes)
    index = []
    for row in agents:
        mates = [j for j in range(n) if codes[j] == codes[row] and j != row]
        opps = [j for j in range(n) if codes[j] != codes[row]][:n_opp]
        if len(mates) != n_team:
            raise ValueError(
                f"observation spec has {n_team} teammate slots but robot row {row} "
                f"has {len(mates)} teammates"
            )
        index.append(mates + opps + [n] * (n_opp - len(opps)))
    out = (
        np.arange(len(agents), dtype=np.int64)[:, None],
        np.array(index, dtype=np.int64).reshape(len(agents), n_team + n_opp),
    )
    if len(_SLOT_CACHE) >= _SLOT_CACHE_MAX:
        _SLOT_CACHE.clear()
    _SLOT_CACHE[key] = out
    return out


def _fixed_blocks(
    world: WorldArrays,
    agents: list[int],
    codes: list[int],
    spec: ObservationSpec,
    targets: list | None,
) -> list[float]:
    """The self, ball, target and goal blocks of every agent, row after row, with the math
    module: the arithmetic of the array formulation, value by value (``np.cos`` /
    ``np.sin`` are libm's ``cos`` / ``sin``; the two distances take ``np.hypot``)."""
    robots = world.robots.tolist()
    b0, b1, b2, b3, b4 = world.ball.tolist()[:5]
    visible = float(world.ball_visible)
    hl = spec.half_length_m
    hw = spec.half_width_m
    cos, sin = math.cos, math.sin
    flat: list[float] = []
    hx: list[float] = []
    hy: list[float] = []
    for a, row in enumerate(agents):
        x, y, yaw, vx, vy, omega = robots[row]
        sign = 1.0 if codes[row] == BLUE else -1.0
        c = cos(yaw)
        s = sin(yaw)
        dx = b0 - x
        dy = b1 - y
        bdx = c * dx + s * dy
        bdy = -s * dx + c * dy
        if targets is None:
            dx = sign * hl - x
            dy = 0.0 - y
        else:
            dx = targets[a][0] - x
            dy = targets[a][1] - y
        tdx = c * dx + s * dy
        tdy = -s * dx + c * dy
        dx = sign * hl - x
        dy = -y
        ox = c * dx + s * dy
        oy = -s * dx + c * dy
        dx = -sign * hl - x
        wx = c * dx + s * dy
        wy = -s * dx + c * dy
        flat += (
            sign * x / hl,
            sign * y / hw,
            sign * c,
            sign * s,
            (c * vx + s * vy) / VEL_SCALE_M_S,
            (-s * vx + c * vy) / VEL_SCALE_M_S,
            omega / OMEGA_SCALE_RAD_S,
            bdx / POS_SCALE_M,
            bdy / POS_SCALE_M,
            0.0,  # distance to the ball, below
            (c * b3 + s * b4) / VEL_SCALE_M_S,
            (-s * b3 + c * b4) / VEL_SCALE_M_S,
            b2 / HEIGHT_SCALE_M,
            visible,
            tdx / POS_SCALE_M,
            tdy / POS_SCALE_M,
            0.0,  # distance to the target, below
            ox / POS_SCALE_M,
            oy / POS_SCALE_M,
            wx / POS_SCALE_M,
            wy / POS_SCALE_M,
        )
        hx += (bdx, tdx)
        hy += (bdy, tdy)
    for i, h in enumerate(np.hypot(hx, hy).tolist()):
        flat[(i >> 1) * _N_FIXED + (16 if i & 1 else 9)] = h / POS_SCALE_M
    return flat


def build_observations(
    world: WorldArrays,
    agents: np.ndarray,
    spec: ObservationSpec,
    targets: np.ndarray | None = None,
    priors: np.ndarray | None = None,
) -> np.ndarray:
    """Observations of several robots of one world at once.

    Args:
        world: the tracker's world (arrays form); robots blue first.
        agents: (k,) row indices into ``world.robots`` of the observing robots.
        spec: the layout; each agent's team must have ``n_team + 1`` robots in the world and
            the other team at least ``n_opp`` (extra opponents are left out).
        targets: (k, 2) field-frame target points (defaults to the attacked goal's centre).
        priors: (k, 6) prior commands as normalised actions; required iff ``spec.prior``.

    Returns:
        (k, spec.size) float32.
    """
    agents = np.asarray(agents, dtype=np.int64)
    k = agents.shape[0]
    robots = world.robots
    team = world.robot_team
    rows = agents.tolist()
    n = robots.shape[0]
    for row in rows:
        if not -n <= row < n:
            robots[agents]  # raises NumPy's IndexError for the row out of range
    codes = team.tolist()
    if targets is not None:
        targets = np.asarray(targets, dtype=np.float64).reshape(k, 2).tolist()
    fixed = _fixed_blocks(world, rows, codes, spec, targets)
    out = None  # the (k, size) float64 vector when there is more than the fixed blocks
    col = _N_FIXED
    n_other = spec.n_team + spec.n_opp
    if n_other:
        first, index = _slot_index(codes, rows, spec.n_team, spec.n_opp)
        out = np.empty((k, spec.size), dtype=np.float64)
        out[:, :_N_FIXED] = np.array(fixed).reshape(k, _N_FIXED)
        # relative blocks of every robot of the world (and a zero row), then each agent's
        # slots gathered from them
        me = robots[agents]
        yaw = me[:, 2]
        cc = np.cos(yaw)[:, None, None]
        ss = np.sin(yaw)[:, None, None]
        d = robots[None, :, _REL_COLUMNS] - me[:, None, _REL_COLUMNS]  # dx, dvx, dy, dvy
        p, q = d[..., :2], d[..., 2:]
        rel = np.empty((k, n + 1, OTHER_SIZE))
        rel[:, n] = 0.0
        rel[:, :n, 0:4:2] = (cc * p + ss * q) / _REL_SCALE
        rel[:, :n, 1:4:2] = (-ss * p + cc * q) / _REL_SCALE
        dyaw = robots[None, :, 2] - yaw[:, None]
        rel[:, :n, 4] = np.cos(dyaw)
        rel[:, :n, 5] = np.sin(dyaw)
        rel[:, :n, 6] = 1.0
        rel[:, :n] *= world.robot_visible.astype(np.float64)[None, :, None]  # invisible: 0
        out[:, col : col + n_other * OTHER_SIZE] = rel[first, index].reshape(
            k, n_other * OTHER_SIZE
        )
        col += n_other * OTHER_SIZE
    else:
        for row in rows:
            if codes.count(codes[row]) != 1:
                raise ValueError(
                    f"observation spec has 0 teammate slots but robot row {row} has teammates"
                )
    if spec.prior:
        if priors is None:
            raise ValueError("this observation spec has a prior block: pass priors")
        prior_rows = np.asarray(priors, dtype=np.float64).reshape(k, ACTION_SIZE)
        if out is None:  # fixed blocks and prior, straight to float32
            flat: list[float] = []
            for a, values in enumerate(prior_rows.tolist()):
                flat += fixed[a * _N_FIXED : (a + 1) * _N_FIXED]
                flat += values
            col += ACTION_SIZE
            assert col == spec.size
            return np.array(flat, dtype=np.float32).reshape(k, col)
        out[:, col : col + ACTION_SIZE] = prior_rows
        col += ACTION_SIZE
    elif priors is not None:
        raise ValueError("priors given but the observation spec has no prior block")
    assert col == spec.size
    if out is None:
        return np.array(fixed, dtype=np.float32).reshape(k, _N_FIXED)
    return out.astype(np.float32)


# ------------------------------------------------------------------ batched (K fields)

# Columns of the fixed blocks that take the six rotated vectors of _fixed_batch, in the order
# self velocity, ball position, ball velocity, target, opponent goal, own goal.
_ROT_X = [4, 7, 10, 14, 17, 19]
_ROT_Y = [5, 8, 11, 15, 18, 20]
_ROT_SCALE = np.array(
    (VEL_SCALE_M_S, POS_SCALE_M, VEL_SCALE_M_S, POS_SCALE_M, POS_SCALE_M, POS_SCALE_M)
)
_DIST = [9, 16]  # distances to the ball and to the target
_DIST_OF = [1, 3]  # ... of these rotated vectors


@dataclass(frozen=True)
class _BatchIndex:
    """What :func:`build_observations_batch` needs of one (team column, agents, spec)."""

    agents: np.ndarray  # (k,) world rows of the observers
    sign: np.ndarray  # (k,) +1 blue, -1 yellow
    slots: np.ndarray  # (k, n_other) world rows of the slots; 0 for an empty slot
    empty: np.ndarray | None  # (k, n_other * 7) bool, entries of empty slots; None if none


@functools.lru_cache(maxsize=256)
def _batch_index(codes: tuple, agents: tuple, n_team: int, n_opp: int) -> _BatchIndex:
    """Checks of :func:`build_observations` on the team layout and its slot rows (the
    errors it raises are not cached)."""
    rows, n = list(agents), len(codes)
    if n_team + n_opp:
        _, index = _slot_index(list(codes), rows, n_team, n_opp)
        empty = np.repeat(index == n, OTHER_SIZE, axis=1)
        slots = np.where(index == n, 0, index)
    else:
        for row in rows:
            if codes.count(codes[row]) != 1:
                raise ValueError(
                    f"observation spec has 0 teammate slots but robot row {row} has teammates"
                )
        slots = np.zeros((len(rows), 0), dtype=np.int64)
        empty = np.zeros((len(rows), 0), dtype=bool)
    sign = np.array([1.0 if codes[row] == BLUE else -1.0 for row in rows])
    for a in (slots, empty, sign):
        a.setflags(write=False)
    return _BatchIndex(np.array(rows, dtype=np.int64), sign, slots, empty if empty.any() else None)


def _fixed_batch(
    world: BatchWorldArrays,
    me: np.ndarray,
    sign: np.ndarray,
    spec: ObservationSpec,
    targets: np.ndarray | None,
    out: np.ndarray,
) -> None:
    """The fixed blocks of :func:`_fixed_blocks` for every field and agent into ``out[...,
    :21]``, with the same float64 operations in the same order, entry by entry."""
    hl = spec.half_length_m
    x, y, yaw = me[..., 0], me[..., 1], me[..., 2]
    c = np.cos(yaw)
    s = np.sin(yaw)
    ball = world.ball[:, None, :]  # (K, 1, 6)
    goal = sign * hl  # (k,)
    dx = np.empty((*x.shape, 6))
    dy = np.empty((*x.shape, 6))
    dx[..., 0] = me[..., 3]
    dy[..., 0] = me[..., 4]
    dx[..., 1] = ball[..., 0] - x
    dy[..., 1] = ball[..., 1] - y
    dx[..., 2] = ball[..., 3]
    dy[..., 2] = ball[..., 4]
    if targets is None:
        dx[..., 3] = goal - x
        dy[..., 3] = 0.0 - y
    else:
        dx[..., 3] = targets[..., 0] - x
        dy[..., 3] = targets[..., 1] - y
    dx[..., 4] = goal - x
    dy[..., 4] = -y
    dx[..., 5] = -sign * hl - x
    dy[..., 5] = dy[..., 4]
    c6 = c[..., None]
    s6 = s[..., None]
    rx = c6 * dx + s6 * dy
    ry = -s6 * dx + c6 * dy
    out[..., 0] = sign * x / hl
    out[..., 1] = sign * y / spec.half_width_m
    out[..., 2] = sign * c
    out[..., 3] = sign * s
    out[..., _ROT_X] = rx / _ROT_SCALE
    out[..., _ROT_Y] = ry / _ROT_SCALE
    out[..., 6] = me[..., 5] / OMEGA_SCALE_RAD_S
    out[..., _DIST] = np.hypot(rx[..., _DIST_OF], ry[..., _DIST_OF]) / POS_SCALE_M
    out[..., 12] = ball[..., 2] / HEIGHT_SCALE_M
    out[..., 13] = world.ball_visible[:, None]


# (robot columns, ball columns, fixed blocks, slot block, prior block) as the C header has them
_C_CONSTANTS = (len(ROBOT_COLUMNS), len(BALL_COLUMNS), _N_FIXED, OTHER_SIZE, ACTION_SIZE)
_BOOL = np.dtype(np.bool_)
_I64 = np.dtype(np.int64)
_ROBOT_COLUMNS = len(ROBOT_COLUMNS)
_BALL_COLUMNS = len(BALL_COLUMNS)


def _load_kernel():
    lib = _native.load()
    _native.check_constants(lib, "obs_constants", _C_CONSTANTS)
    return lib.obs_batch


_kernel = ProcessKernel("observation C hot path", _load_kernel)
"""The C ``obs_batch`` for a backend, or None for the NumPy reference (``"auto"`` warns
once per process when the C path cannot be built)."""


def batch_backend(backend: str = "auto") -> str:
    """The backend :func:`build_observations_batch` runs for ``backend``: ``"c"`` or
    ``"numpy"``.

    Raises:
        ValueError: an unknown backend.
        NativeBuildError: ``backend="c"`` and the C hot path cannot be built.
    """
    return _kernel.backend(backend)


@dataclass(frozen=True)
class _NativePlan:
    """The C layout of one (team column, agents, spec, n) and what it points into."""

    layout: _native.Layout
    address: int  # of layout
    arrays: tuple[np.ndarray, ...]  # agents, sign, slots: kept alive for the layout
    spec: ObservationSpec  # kept alive: the cache is keyed by its id
    k: int
    size: int


_PLANS: dict[tuple, _NativePlan] = {}
_PLANS_MAX = 256


def _native_plan(codes: tuple, agents: tuple, spec: ObservationSpec, n: int) -> _NativePlan:
    """The C layout of :func:`build_observations_batch` for these inputs. Raises (and caches
    nothing) where :func:`_batch_numpy` raises (its own error is then the one reported), and
    where the team column does not match the robots' rows."""
    for row in agents:
        if not -n <= row < n:
            raise IndexError(f"agent row {row} out of range for {n} robots")
    index = _batch_index(codes, agents, spec.n_team, spec.n_opp)
    if len(codes) != n:
        raise ValueError(f"{len(codes)} team codes for {n} robot rows")
    k = len(agents)
    n_other = spec.n_team + spec.n_opp
    rows = np.ascontiguousarray(np.where(index.agents < 0, index.agents + n, index.agents))
    slots = index.slots
    if index.empty is not None:
        slots = np.where(index.empty[:, ::OTHER_SIZE], -1, slots)
    slots = np.ascontiguousarray(slots, dtype=np.int64).reshape(k, n_other)
    sign = np.ascontiguousarray(index.sign, dtype=np.float64)
    layout = _native.Layout(
        k=k,
        n=n,
        n_other=n_other,
        size=spec.size,
        prior=int(spec.prior),
        half_length=spec.half_length_m,
        half_width=spec.half_width_m,
        pos_scale=POS_SCALE_M,
        vel_scale=VEL_SCALE_M_S,
        omega_scale=OMEGA_SCALE_RAD_S,
        height_scale=HEIGHT_SCALE_M,
        agents=rows.ctypes.data,
        sign=sign.ctypes.data,
        slots=slots.ctypes.data,
    )
    plan = _NativePlan(layout, ctypes.addressof(layout), (rows, sign, slots), spec, k, spec.size)
    if len(_PLANS) >= _PLANS_MAX:
        _PLANS.clear()
    # keyed by the spec's identity (hashing a dataclass costs more than the C call); the plan
    # holds the spec, so that id is not reused while the entry lives
    _PLANS[(codes, agents, id(spec), n)] = plan
    return plan


def _batch_native(kernel, world, agents, spec, targets, priors) -> np.ndarray | None:
    """:func:`build_observations_batch` through the C kernel; None where the inputs are not
    of the documented kinds or raise (the NumPy reference then answers, or raises)."""
    robots = world.robots
    robot_visible = world.robot_visible
    ball = world.ball
    ball_visible = world.ball_visible
    shape = robots.shape
    if (
        len(shape) != 3
        or shape[2] != _ROBOT_COLUMNS
        or robot_visible.shape != shape[:2]
        or ball.shape != (shape[0], _BALL_COLUMNS)
        or ball_visible.shape != shape[:1]
        or robot_visible.dtype != _BOOL
        or ball_visible.dtype != _BOOL
    ):
        return None
    n_fields, n = shape[0], shape[1]
    if type(agents) is not np.ndarray or agents.dtype != _I64:
        agents = np.asarray(agents, dtype=np.int64)
    if agents.ndim != 1:
        return None
    rows = tuple(agents.tolist())
    codes = tuple(world.robot_team.tolist())
    plan = _PLANS.get((codes, rows, id(spec), n))
    if plan is None:
        try:
            plan = _native_plan(codes, rows, spec, n)
        except (ValueError, IndexError):
            return None
    k = plan.k
    if spec.prior:
        if priors is None:
            raise ValueError("this observation spec has a prior block: pass priors")
        priors = np.ascontiguousarray(priors, dtype=np.float64).reshape(n_fields, k, ACTION_SIZE)
    elif priors is not None:
        raise ValueError("priors given but the observation spec has no prior block")
    if targets is not None:
        targets = np.ascontiguousarray(targets, dtype=np.float64).reshape(n_fields, k, 2)
    robots = np.ascontiguousarray(robots, dtype=np.float64)
    ball = np.ascontiguousarray(ball, dtype=np.float64)
    robot_visible = np.ascontiguousarray(robot_visible)
    ball_visible = np.ascontiguousarray(ball_visible)
    out = np.empty((n_fields, k, plan.size), dtype=np.float32)
    address = data_address
    kernel(
        plan.address,
        n_fields,
        address(robots),
        address(robot_visible),
        address(ball),
        address(ball_visible),
        None if targets is None else address(targets),
        None if priors is None else address(priors),
        address(out),
    )
    return out


def build_observations_batch(
    world: BatchWorldArrays,
    agents: np.ndarray,
    spec: ObservationSpec,
    targets: np.ndarray | None = None,
    priors: np.ndarray | None = None,
    backend: str = "auto",
) -> np.ndarray:
    """:func:`build_observations` of the same agents in each of ``K`` fields at once.

    ``out[f]`` equals ``build_observations(world.field(f), agents, spec, targets[f],
    priors[f])`` bit for bit: the same float64 operations entry by entry, cast to float32
    once. The index arrays of the teammate and opponent slots (and the C layout) are cached
    per (team column, agents, spec).

    Two backends run that arithmetic: ``"c"`` (``csrc/observation_batch.c`` through ctypes;
    about 4 µs of call overhead on top of the arithmetic) and ``"numpy"`` (the reference);
    ``"auto"`` takes C when it compiles and otherwise NumPy, with one :class:`RuntimeWarning`
    per process. The C backend calls libm's ``cos``, ``sin`` and ``hypot``, which are what
    ``math.cos`` / ``math.sin`` and NumPy's float64 ``np.cos``, ``np.sin`` and ``np.hypot``
    call (measured equal over millions of inputs; the scalar builder already relies on it;
    ``math.hypot`` is Python's own and is used by neither), so the backends agree bit for
    bit, with no ulp tolerance; the tests check it over many random worlds. Inputs that are
    not of the documented kinds (visibility not boolean, a team column of another length
    than the robots) and calls that raise go to the NumPy reference whatever the backend.

    Args:
        world: the fields' worlds (arrays form); robots blue first, the same in every field.
        agents: (k,) row indices into ``world.robots[f]`` of the observing robots.
        spec: the layout, as for :func:`build_observations`.
        targets: (K, k, 2) field-frame target points (defaults to the attacked goal's centre).
        priors: (K, k, 6) prior commands as normalised actions; required iff ``spec.prior``.
        backend: ``"auto"``, ``"c"`` or ``"numpy"``.

    Returns:
        (K, k, spec.size) float32.

    Raises:
        IndexError: an agent row out of range.
        ValueError: as :func:`build_observations` (team sizes, prior block); an unknown
            backend.
        NativeBuildError: ``backend="c"`` and the C hot path cannot be built.
    """
    kernel = _kernel(backend)
    if kernel is not None:
        out = _batch_native(kernel, world, agents, spec, targets, priors)
        if out is not None:
            return out
    return _batch_numpy(world, agents, spec, targets, priors)


def _batch_numpy(
    world: BatchWorldArrays,
    agents: np.ndarray,
    spec: ObservationSpec,
    targets: np.ndarray | None,
    priors: np.ndarray | None,
) -> np.ndarray:
    """The NumPy reference of :func:`build_observations_batch`."""
    robots = world.robots
    n_fields, n = robots.shape[:2]
    agents = np.asarray(agents, dtype=np.int64)
    k = agents.shape[0]
    rows = agents.tolist()
    for row in rows:
        if not -n <= row < n:
            robots[:, agents]  # raises NumPy's IndexError for the row out of range
    index = _batch_index(tuple(world.robot_team.tolist()), tuple(rows), spec.n_team, spec.n_opp)
    if spec.prior:
        if priors is None:
            raise ValueError("this observation spec has a prior block: pass priors")
        priors = np.asarray(priors, dtype=np.float64).reshape(n_fields, k, ACTION_SIZE)
    elif priors is not None:
        raise ValueError("priors given but the observation spec has no prior block")
    if targets is not None:
        targets = np.asarray(targets, dtype=np.float64).reshape(n_fields, k, 2)
    me = robots[:, index.agents]  # (K, k, 6)
    out = np.empty((n_fields, k, spec.size), dtype=np.float32)
    fixed = np.empty((n_fields, k, _N_FIXED))
    _fixed_batch(world, me, index.sign, spec, targets, fixed)
    out[..., :_N_FIXED] = fixed
    col = _N_FIXED
    n_other = spec.n_team + spec.n_opp
    if n_other:
        other = robots[:, index.slots]  # (K, k, n_other, 6)
        yaw = me[..., 2]
        cc = np.cos(yaw)[..., None, None]
        ss = np.sin(yaw)[..., None, None]
        d = other[..., _REL_COLUMNS] - me[:, :, None, _REL_COLUMNS]  # dx, dvx, dy, dvy
        p, q = d[..., :2], d[..., 2:]
        rel = np.empty((n_fields, k, n_other, OTHER_SIZE))
        rel[..., 0:4:2] = (cc * p + ss * q) / _REL_SCALE
        rel[..., 1:4:2] = (-ss * p + cc * q) / _REL_SCALE
        dyaw = other[..., 2] - yaw[..., None]
        rel[..., 4] = np.cos(dyaw)
        rel[..., 5] = np.sin(dyaw)
        rel[..., 6] = 1.0
        rel *= world.robot_visible[:, index.slots, None].astype(np.float64)  # invisible: 0
        width = n_other * OTHER_SIZE
        block = rel.reshape(n_fields, k, width)
        if index.empty is not None:
            block[:, index.empty] = 0.0  # as the zero row of build_observations
        out[..., col : col + width] = block
        col += width
    if spec.prior:
        out[..., col : col + ACTION_SIZE] = priors
        col += ACTION_SIZE
    assert col == spec.size
    return out
