"""The communication module's sequence rule: which received frames are stale.

Frame sequence numbers are uint16 (:mod:`firmware_model.frame`) and wrap around. A command
whose sequence ``s`` is equal to or behind the last applied ``L`` by less than half the
sequence space (``(L - s) mod 65536 < 32768``, so 65535 -> 0 is a step forward) is stale:
the firmware counts it and treats it as a missed frame (see
:class:`~firmware_model.firmware.Firmware`). Once the watchdog has stopped the robot any
sequence is taken again. :func:`stage_numpy` is the NumPy reference of ``fw_stage`` in
``csrc/firmware.c`` (:func:`bind_stage`), which stages the frames of one delivery.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SEQUENCE_MODULUS",
    "bind_stage",
    "sequence_is_stale",
    "sequence_row",
    "stage_numpy",
]

SEQUENCE_MODULUS = 1 << 16
"""Frame sequence numbers are uint16 and wrap around (``firmware_model.frame``)."""
_HALF_SEQUENCE = SEQUENCE_MODULUS // 2


def sequence_is_stale(sequence: int | NDArray, last: int | NDArray) -> bool | NDArray:
    """Whether a frame with ``sequence`` is stale against the ``last`` one applied (the
    communication module's rule, see the module docstring): ``last >= 0`` and ``(last -
    sequence) mod 65536 < 32768``. ``last = -1`` means none applied yet (nothing is stale)."""
    s = np.asarray(sequence, dtype=np.int64)
    L = np.asarray(last, dtype=np.int64)
    out = (L >= 0) & (((L - s) & (SEQUENCE_MODULUS - 1)) < _HALF_SEQUENCE)
    return bool(out) if out.ndim == 0 else out


def stage_numpy(
    rows: NDArray[np.int32],
    sequence: NDArray[np.int32],
    command: NDArray[np.int32],
    last_sequence: NDArray[np.int32],
    missed: NDArray[np.int32],
    watchdog_frames: int,
    stale: NDArray[np.int64],
) -> None:
    """The sequence check of staging, in NumPy (the reference of ``fw_stage`` in
    ``csrc/firmware.c``): ``rows`` (m, n, 8) and ``sequence`` (m, n) (-1: unchecked) of m
    frames in arrival order; writes each robot's last row taken into ``command`` (n, 8)
    (zeros when none) and updates ``last_sequence`` and ``stale`` (n,) in place."""
    last = np.where((missed > 0) & (missed >= watchdog_frames), -1, last_sequence)
    out = np.zeros(command.shape, dtype=np.int32)
    for r, s in zip(rows, sequence, strict=True):
        valid = r[:, 0] != 0
        checked = valid & (s >= 0)
        old = checked & (last >= 0) & (((last - s) & (SEQUENCE_MODULUS - 1)) < _HALF_SEQUENCE)
        take = valid & ~old
        stale += old
        last = np.where(take & checked, s & (SEQUENCE_MODULUS - 1), last)
        out[take] = r[take]
    command[...] = out
    last_sequence[...] = last


def bind_stage(lib: ctypes.CDLL) -> Callable[..., None]:
    """``fw_stage`` of the firmware library, typed (idempotent)."""
    fn = lib.fw_stage
    if fn.argtypes is None:
        i32, ptr = ctypes.c_int32, ctypes.c_void_p
        fn.argtypes = [i32, i32, ptr, ptr, ptr, ptr, ptr, i32, ptr]
        fn.restype = None
    return fn


def sequence_row(sequence: int | Sequence[int | None] | None, n: int) -> list[int]:
    """One frame's sequence per robot as ints, -1 for none; raises ValueError when bad."""
    if sequence is None:
        return [-1] * n
    if isinstance(sequence, (int, np.integer)) and not isinstance(sequence, bool):
        values: list[int | None] = [int(sequence)] * n
    else:
        try:
            values = list(sequence)  # type: ignore[arg-type]
        except TypeError:
            raise ValueError(
                f"sequence must be an integer in 0..65535, one per robot, or None, got {sequence!r}"
            ) from None
        if len(values) != n:
            raise ValueError(f"expected {n} sequence numbers, got {len(values)}")
    out = []
    for v in values:
        if v is None:
            out.append(-1)
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v <= 0xFFFF:
            out.append(int(v))
        else:
            raise ValueError(f"a sequence number is an integer in 0..65535 or None, got {v!r}")
    return out
