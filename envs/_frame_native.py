"""Build and load the C frame loop (``csrc/frame.c``) with ctypes.

``frame.c`` runs a whole 1/60 s command frame of a field (:class:`~envs.core.Core`; firmware,
ball sensor, kicks, ball model, dribbler and ``mj_step1`` / ``mj_step2`` for every physics
step) in one call. It is compiled together with the firmware's hot path
(``firmware_model/csrc/firmware.c``, with the firmware's own :data:`~firmware_model.native.
CFLAGS`, so that both give the same bits) against the headers of the installed ``mujoco``
package, and linked to that package's ``libmujoco`` by absolute path with an rpath to its
directory: the library the Python bindings have loaded already, found by its soname.

It is built and cached as every C hot path is (:class:`firmware_model.native.NativeLibrary`:
``envs/_build/frame_<hash>.so`` or the user cache, built atomically on first use), the hash
covering the six sources, the whole compiler command (mujoco's paths included) and the mujoco
version, so that an edit or a mujoco upgrade triggers a rebuild.

The same library holds the batched core's host-side pipeline (``csrc/pipeline.c``: the
vision capture and poll of :class:`~envs.vision_batch.BatchVision`, the radio queue of
:class:`~envs.core.Core`), whose state structs are mirrored here too
(:class:`PipelineVision`, :class:`PipelineRadio`), and the one call that runs a whole
frame of every field of :class:`~envs.core.Core` (``pl_core_step``, :class:`PipelineCore`).

The ctypes structures below mirror ``csrc/frame.h``; :func:`load` checks their sizes (and the
firmware's) against the library and the mujoco header version against the loaded mujoco.
Nothing is compiled on import: :class:`SimBall` and :class:`SimParams` are plain ctypes
structures that :mod:`envs.ball` uses whichever backend steps.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import mujoco

from firmware_model import native as _fw_native

__all__ = [
    "PL_MAX_ROBOTS",
    "SIM_MAX_ROBOTS",
    "FrameBuildError",
    "PipelineCore",
    "PipelineRadio",
    "PipelineVision",
    "SimBall",
    "SimContext",
    "SimKick",
    "SimParams",
    "library_path",
    "load",
    "mujoco_paths",
]

SIM_MAX_ROBOTS = 12
"""Robots a frame can hold (``SIM_MAX_ROBOTS``: six per team)."""

PL_MAX_ROBOTS = 12
"""Robots a radio queue can hold (``PL_MAX_ROBOTS`` in ``csrc/pipeline.h``)."""

_CSRC = Path(__file__).resolve().parent / "csrc"
_FW_CSRC = Path(_fw_native.__file__).resolve().parent / "csrc"
_SOURCES = (
    _CSRC / "frame.c",
    _CSRC / "frame.h",
    _FW_CSRC / "firmware.c",
    _FW_CSRC / "firmware.h",
    _CSRC / "pipeline.c",
    _CSRC / "pipeline.h",
)

_i32 = ctypes.c_int32
_i64 = ctypes.c_int64
_f64 = ctypes.c_double
_ptr = ctypes.c_void_p


class FrameBuildError(_fw_native.NativeBuildError):
    """The C frame loop could not be compiled or loaded."""


class SimParams(ctypes.Structure):
    """Mirror of ``sim_params``: the constants of the ball model, sensor, kicker, dribbler."""

    _fields_ = [
        ("n_robots", _i32),
        ("steps", _i32),
        ("ball_qpos", _i32),
        ("ball_qvel", _i32),
        ("ball_xfrc", _i32),
        ("robot_xfrc", _i32 * SIM_MAX_ROBOTS),
        ("h", _f64),
        ("mass", _f64),
        ("radius", _f64),
        ("z_ground", _f64),
        ("switch_ratio", _f64),
        ("d_slide", _f64),
        ("d_roll", _f64),
        ("dv_slide", _f64),
        ("dv_roll", _f64),
        ("ez", _f64),
        ("exy_first", _f64),
        ("exy_other", _f64),
        ("v_hop_min", _f64),
        ("vz_impact", _f64),
        ("impact_tol2", _f64),
        ("front", _f64),
        ("sensor_far", _f64),
        ("half_width", _f64),
        ("reach2", _f64),
        ("pull", _f64),
        ("k_lat", _f64),
        ("c_lat", _f64),
        ("c_rad", _f64),
        ("dribble_full", _f64),
        ("kick_arm", _f64),
        ("chip_cos", _f64),
        ("chip_sin", _f64),
    ]


class SimBall(ctypes.Structure):
    """Mirror of ``sim_ball``: the ball model's state (:class:`envs.ball.BallPhysics`)."""

    _fields_ = [
        ("v_switch", _f64),
        ("ex", _f64),
        ("ey", _f64),
        ("hops", _i32),
        ("in_flight", _i32),
        ("n_held", _i32),
        ("held", _i32 * SIM_MAX_ROBOTS),
    ]


class SimKick(ctypes.Structure):
    """Mirror of ``sim_kick``: one kick that hit the ball."""

    _fields_ = [
        ("robot", _i32),
        ("step", _i32),
        ("chip", _i32),
        ("pad_", _i32),
        ("speed", _f64),
    ]


class SimContext(ctypes.Structure):
    """Mirror of ``sim_context``: the pointers one frame needs."""

    _fields_ = [
        ("m", _ptr),
        ("d", _ptr),
        ("p", _ptr),
        ("ball", _ptr),
        ("fw_p", _ptr),
        ("fw_b", _ptr),
        ("ball_sensor", _ptr),
        ("kicks", _ptr),
        ("max_kicks", _i32),
        ("ball_geom", _i32),
        ("geom_robot", _ptr),
        ("touched", _ptr),
        ("touch_order", _ptr),
        ("n_touch", _ptr),
        ("last_touch", _ptr),
    ]


class PipelineVision(ctypes.Structure):
    """Mirror of ``pl_vision``: :class:`~envs.vision_batch.BatchVision`'s state (pointers
    to its arrays) for the C capture and poll."""

    _fields_ = [
        ("n_fields", _i32),
        ("n_robots", _i32),
        ("cap", _i32),
        ("rounds", _i32),
        ("noisy", _i32),
        ("ball_miss", _i32),
        ("robot_miss", _i32),
        ("pad_", _i32),
        ("cam_x", _f64),
        ("cam_y", _f64),
        ("h0", _f64),
        ("cam_h", _f64),
        ("plane_depth", _f64),
        ("p_ball", _f64),
        ("p_robot", _f64),
        ("time_eps", _f64),
        ("scale", _ptr),
        ("delay", _ptr),
        ("sent_delay", _ptr),
        ("head", _ptr),
        ("count", _ptr),
        ("frame_number", _ptr),
        ("last_capture", _ptr),
        ("times", _ptr),
        ("fnum", _ptr),
        ("meas", _ptr),
        ("seen", _ptr),
        ("noise", _ptr),
        ("u_ball", _ptr),
        ("u_robot", _ptr),
        ("o_times", _ptr),
        ("o_meas", _ptr),
        ("o_seen", _ptr),
        ("o_fnum", _ptr),
        ("o_present", _ptr),
    ]


class PipelineRadio(ctypes.Structure):
    """Mirror of ``pl_radio``: :class:`~envs.radio_queue.RadioQueue`'s frames in flight (pointers
    to its arrays, per team code) for the C send and stage."""

    _fields_ = [
        ("n_fields", _i32),
        ("n_robots", _i32),
        ("n_teams", _i32),
        ("steps", _i32),
        ("watchdog_frames", _i32),
        ("pad_", _i32),
        ("teams", _i32 * 2),
        ("q", _i32 * 2),
        ("n_rows", _i32 * 2),
        ("rows", (_i32 * PL_MAX_ROBOTS) * 2),
        ("steps_dt", _f64),
        ("kdt", _ptr),
        ("arrival", _ptr * 2),
        ("order", _ptr * 2),
        ("payload", _ptr * 2),
        ("bad", _ptr * 2),
        ("seq", _ptr * 2),
        ("sequence", _ptr),
        ("accepted", _ptr),
        ("commands", _ptr),
        ("staged_seq", _ptr),
        ("last_sequence", _ptr),
        ("missed", _ptr),
        ("stale", _ptr),
    ]


class PipelineCore(ctypes.Structure):
    """Mirror of ``pl_core``: one frame of every field of :class:`~envs.core.Core` in one
    call (``pl_core_step``)."""

    _fields_ = [
        ("radio", _ptr),
        ("vision", _ptr),
        ("ctx", _ptr),
        ("n_fields", _i32),
        ("nq", _i32),
        ("nv", _i32),
        ("ball_q", _i32),
        ("frame_time", _f64),
        ("send_no", _i64),
        ("t_arr", _ptr),
        ("rows", _ptr),
        ("t", _ptr),
        ("t0", _ptr),
        ("slot_out", _ptr),
        ("deliver", _ptr),
        ("post", _ptr),
        ("t_del", _ptr),
        ("rare", _ptr),
        ("n_kicks", _ptr),
        ("kicked", _ptr),
        ("qpos", _ptr),
        ("qvel", _ptr),
        ("out", _ptr),
        ("n_robots", _i32),
        ("ball_v", _i32),
        ("true_robots", _ptr),
        ("true_ball", _ptr),
        ("track", _ptr),
        ("world", _ptr),
        ("tracker", _ptr),
        ("track_frames", _ptr),
        ("n_track_frames", _i32),
        ("pad_", _i32),
        ("world_query", _ptr),
        ("frame", _ptr),
    ]


def mujoco_paths() -> tuple[Path, Path]:
    """The installed mujoco package's include directory and shared library.

    Raises:
        FrameBuildError: the package ships no headers or no library.
    """
    root = Path(mujoco.__file__).resolve().parent
    include = root / "include"
    if not (include / "mujoco" / "mujoco.h").is_file():
        raise FrameBuildError(f"the mujoco package at {root} ships no headers (include/mujoco)")
    if sys.platform == "darwin":
        names = [f"libmujoco.{mujoco.__version__}.dylib", "libmujoco*.dylib"]
    else:
        names = [f"libmujoco.so.{mujoco.__version__}", "libmujoco.so*"]
    for pattern in names:
        found = sorted(root.glob(pattern))
        if found:
            return include, found[0]
    raise FrameBuildError(f"no libmujoco shared library in {root}")


def _include_args() -> tuple[str, ...]:
    include, _ = mujoco_paths()
    return (f"-I{include}", f"-I{_FW_CSRC}")


def _link_args() -> tuple[str, ...]:
    _, lib = mujoco_paths()
    return (str(lib), f"-Wl,-rpath,{lib.parent}")


def _mujoco_version() -> str:
    return mujoco.__version__


def _configure(lib: ctypes.CDLL) -> None:
    _fw_native.bind(
        lib,
        {
            "sim_header_version": (ctypes.c_int, []),
            "sim_frame": (_i32, [_ptr, _i32]),
            "sim_frame_batch": (None, [_ptr, _i32, _ptr, _ptr, _ptr, _ptr, _ptr]),
            "pl_mod": (_f64, [_f64, _f64]),
            "pl_vision_observe": (
                _i32,
                [_ptr, _i32, _ptr, _ptr, _ptr, _i64, _i32, _ptr, _i64, _i64],
            ),
            "pl_vision_poll": (_i32, [_ptr, _i32, _ptr, _ptr, _i64]),
            "pl_radio_send": (_i32, [_ptr, _i32, _ptr, _ptr, _ptr, _i64, _ptr]),
            "pl_radio_stage": (_i32, [_ptr, _i32, _ptr, _ptr, _ptr, _ptr, _ptr, _ptr]),
            "pl_core_step": (_i32, [_ptr]),
        },
    )
    _fw_native.check_sizes(
        lib,
        FrameBuildError,
        {
            "sim_params_size": ctypes.sizeof(SimParams),
            "sim_ball_size": ctypes.sizeof(SimBall),
            "sim_kick_size": ctypes.sizeof(SimKick),
            "sim_context_size": ctypes.sizeof(SimContext),
            "sim_fw_params_size": ctypes.sizeof(_fw_native.Params),
            "sim_fw_buffers_size": ctypes.sizeof(_fw_native.Buffers),
            "pl_vision_size": ctypes.sizeof(PipelineVision),
            "pl_radio_size": ctypes.sizeof(PipelineRadio),
            "pl_core_size": ctypes.sizeof(PipelineCore),
        },
    )
    header, runtime = lib.sim_header_version(), mujoco.mj_version()
    if header != runtime:
        raise FrameBuildError(f"built against mujoco headers {header}, mujoco {runtime} loaded")


FRAME = _fw_native.NativeLibrary(
    name="frame",
    package_dir=Path(__file__).resolve().parent,
    sources=_SOURCES,
    configure=_configure,
    error=FrameBuildError,
    what="the frame loop",
    compile_args=_include_args,
    link_args=_link_args,
    key=_mujoco_version,
)
"""The frame loop's library (``frame.c``, ``pipeline.c`` and the firmware's ``firmware.c``)."""


def library_path() -> Path:
    """Where the compiled library for the current sources, compiler and mujoco lives (or
    will); an already built one in any cache directory is preferred.

    Raises:
        FrameBuildError: no writable cache directory, or no mujoco headers / library.
    """
    return FRAME.path()


def load() -> ctypes.CDLL:
    """Compile (if needed) and load the frame loop; the result is cached per process.

    Returns:
        The library with ``sim_frame`` typed ``(sim_context*, int32) -> int32``, and the
        ``sim_frame_batch`` and ``pl_*`` functions typed.

    Raises:
        FrameBuildError: no compiler, a compile error, a struct layout mismatch, or headers
            of another mujoco version than the one loaded.
    """
    return FRAME.load()
