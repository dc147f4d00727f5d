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
import functools
import struct
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from firmware_model.native import CMD_FIELDS, data_address

__all__ = [
    "MAX_STAGED",
    "SEQUENCE_MODULUS",
    "FrameStager",
    "bind_stage",
    "sequence_is_stale",
    "sequence_row",
    "stage_numpy",
]

SEQUENCE_MODULUS = 1 << 16
"""Frame sequence numbers are uint16 and wrap around (``firmware_model.frame``)."""
_HALF_SEQUENCE = SEQUENCE_MODULUS // 2
MAX_STAGED = 8
"""Frames of one delivery that :class:`FrameStager` stages without allocating."""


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


class FrameStager:
    """Writes the commands that one delivery brings into a firmware's command buffer, under
    the sequence rule (``fw_stage``, or :func:`stage_numpy` without the C library): the
    staging of :meth:`~firmware_model.firmware.Firmware.stage_commands` and
    :meth:`~firmware_model.firmware.Firmware.stage_frames`, whose docstrings say the rule.

    Args:
        command: the (n, 8) int32 command buffer.
        last_sequence, missed, stale: the communication module's state (n,).
        watchdog_frames: the watchdog's length in frames.
        flat: one frame's commands (a sequence of ``RobotCommand | None``) as the buffer's
            flat int list.
        lib: the firmware's C library, or None for the NumPy reference.
    """

    def __init__(
        self,
        command: NDArray[np.int32],
        last_sequence: NDArray[np.int32],
        missed: NDArray[np.int32],
        stale: NDArray[np.int64],
        watchdog_frames: int,
        flat: Callable[[Sequence[object]], list[int]],
        lib: ctypes.CDLL | None = None,
    ) -> None:
        n = self._n = int(command.shape[0])
        self._command, self._last, self._missed, self._stale = command, last_sequence, missed, stale
        self._wf = watchdog_frames
        self._flat = flat
        self._pack_command = functools.partial(
            struct.Struct(f"={n * CMD_FIELDS}i").pack_into, memoryview(command).cast("B"), 0
        )
        # the rows and sequence numbers of up to MAX_STAGED frames, packed in place before
        # fw_stage (slot 0: the one frame of stage_commands)
        self._rows_m = np.zeros((MAX_STAGED, n, CMD_FIELDS), dtype=np.int32)
        self._seq_m = np.full((MAX_STAGED, n), -1, dtype=np.int32)
        self._rows1, self._seq1 = self._rows_m[:1], self._seq_m[:1]
        self._row_struct = struct.Struct(f"={n * CMD_FIELDS}i")
        self._seq_struct = struct.Struct(f"={n}i")
        self._pack_rows = functools.partial(
            self._row_struct.pack_into, memoryview(self._rows_m).cast("B"), 0
        )
        self._pack_sequence = functools.partial(
            self._seq_struct.pack_into, memoryview(self._seq_m).cast("B"), 0
        )
        self._c_stage = None if lib is None else bind_stage(lib)
        if self._c_stage is None:
            self._stage_one = self._stage_one_numpy
        else:
            self._stage_one = functools.partial(
                self._c_stage,
                n,
                1,
                *map(data_address, (self._rows1, self._seq1, command, last_sequence, missed)),
                watchdog_frames,
                data_address(stale),
            )

    def stage_commands(
        self, commands: Sequence[object], sequence: int | Sequence[int | None] | None
    ) -> None:
        """Stage one frame's commands (``None`` sequence: unchecked)."""
        if len(commands) != self._n:
            raise ValueError(f"expected {self._n} commands, got {len(commands)}")
        if sequence is None:
            self._pack_command(*self._flat(commands))
            return
        if type(sequence) is int and 0 <= sequence <= 0xFFFF:  # the common case, fast
            self._pack_sequence(*[sequence] * self._n)
        else:
            self._pack_sequence(*sequence_row(sequence, self._n))
        self._pack_rows(*self._flat(commands))
        self._stage_one()

    def stage_frames(
        self, frames: Sequence[tuple[Sequence[object], int | Sequence[int | None] | None]]
    ) -> None:
        """Stage the ``(commands, sequence)`` frames of one delivery, in arrival order."""
        if len(frames) == 1:  # the common case: one frame per delivery
            commands, sequence = frames[0]
            if sequence is None:
                sequence = [None] * self._n
            self.stage_commands(commands, sequence)
            return
        n = self._n
        m = len(frames)
        if m > MAX_STAGED:
            rows = np.zeros((m, n, CMD_FIELDS), dtype=np.int32)
            seq = np.empty((m, n), dtype=np.int32)
        else:
            rows, seq = self._rows_m[:m], self._seq_m[:m]
        row_bytes, seq_bytes = self._row_struct.size, self._seq_struct.size
        mv_rows, mv_seq = memoryview(rows).cast("B"), memoryview(seq).cast("B")
        for f, (commands, sequence) in enumerate(frames):
            if len(commands) != n:
                raise ValueError(f"expected {n} commands, got {len(commands)}")
            if type(sequence) is int and 0 <= sequence <= 0xFFFF:
                self._seq_struct.pack_into(mv_seq, f * seq_bytes, *[sequence] * n)
            else:
                self._seq_struct.pack_into(mv_seq, f * seq_bytes, *sequence_row(sequence, n))
            self._row_struct.pack_into(mv_rows, f * row_bytes, *self._flat(commands))
        self._stage_sequenced(rows, seq)

    def _stage_one_numpy(self) -> None:
        self._stage_sequenced(self._rows1, self._seq1)

    def _stage_sequenced(self, rows: NDArray[np.int32], seq: NDArray[np.int32]) -> None:
        """``fw_stage`` (C) or :func:`stage_numpy` on (m, n, 8) rows."""
        if self._c_stage is not None:
            self._c_stage(
                self._n,
                rows.shape[0],
                data_address(rows),
                data_address(seq),
                data_address(self._command),
                data_address(self._last),
                data_address(self._missed),
                self._wf,
                data_address(self._stale),
            )
        else:
            stage_numpy(rows, seq, self._command, self._last, self._missed, self._wf, self._stale)
