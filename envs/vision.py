"""Simulated SSL-Vision: a 60 Hz camera with noise, latency and missed detections.

:class:`VisionConfig` is the camera's configuration; the model itself,
:class:`envs.vision_batch.BatchVision`, runs it on K >= 1 fields at once (a NumPy reference
and its C hot path): the core hands it the true ball and robot poses at each camera
capture, and it hands back the detection frames that have reached the host by then, which
the host's tracker consumes exactly as it consumes decoded SSL-Vision packets.

What is modelled, per frame:

* Gaussian position noise on the ball and on each robot, Gaussian noise on robot yaw
  (yaw wrapped to [-pi, pi) afterwards);
* a delay from capture to arrival at the host of ``transport_delay_s + processing_delay_s``;
  the frame's ``t_sent`` is ``t_capture + processing_delay_s`` (the vision processor's
  time), ``t_received`` the arrival time;
* independent misses: the ball with ``ball_miss_probability`` per frame, each robot with
  ``robot_miss_probability``;
* the projection of a ball in the air. SSL-Vision finds the ball blob in the image and
  intersects the camera ray through it with the plane of a resting ball's centre (height
  ``ball_plane_height_m``). A chipped ball at height z > that plane therefore appears
  farther from the camera than it is: with the camera at ``(cx, cy, H)`` and the ball at
  ``(x, y, z)`` the detection lies at ``c + (p - c) * (H - h0) / (H - z)`` with
  ``h0 = ball_plane_height_m``. Balls at or below the plane are reported where they are.
  Robots are not projected: SSL-Vision is told the robot height and projects their
  patterns onto that plane, so their positions come out right.

Not modelled: several cameras and their overlap, field-of-view edges, occlusion of the
ball by robots, false ball blobs, timing jitter, misidentified robot ids.

Defaults are ER-Force's RC2021 realism preset (``VisionConfig.rc2021()``): ball 1.0 mm,
robot 1.3 mm, yaw 0.01 rad, 35 ms transport + 10 ms processing, 5 % missed ball detections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from classical.field import BallConfig
from firmware_model.config import FRAME_RATE_HZ

_TIME_EPS = 1e-9
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class VisionConfig:
    """Parameters of the simulated vision.

    Attributes:
        frame_rate_hz: camera rate (SSL-Vision cameras run at 60 Hz or more; default the
            paper's 60 Hz command loop, ``firmware_model.config.FRAME_RATE_HZ``).
        ball_sigma_m: standard deviation of the ball position noise, per axis.
        robot_sigma_m: standard deviation of the robot position noise, per axis.
        yaw_sigma_rad: standard deviation of the robot yaw noise.
        transport_delay_s: capture to arrival at the host, less the processing time.
        processing_delay_s: capture to ``t_sent`` (image processing in SSL-Vision).
        ball_miss_probability: probability that a frame has no ball.
        robot_miss_probability: probability that a frame misses a given robot.
        camera_height_m: camera height above the field.
        camera_xy_m: camera position over the field (default: above the centre).
        ball_plane_height_m: height of the plane SSL-Vision projects ball blobs onto, the
            centre of a resting ball (default ``BallConfig().radius_m``, 21.5 mm).
        camera_id: ``camera_id`` written on the frames.
    """

    frame_rate_hz: float = float(FRAME_RATE_HZ)
    ball_sigma_m: float = 0.0010
    robot_sigma_m: float = 0.0013
    yaw_sigma_rad: float = 0.01
    transport_delay_s: float = 0.035
    processing_delay_s: float = 0.010
    ball_miss_probability: float = 0.05
    robot_miss_probability: float = 0.0
    camera_height_m: float = 4.0
    camera_xy_m: tuple[float, float] = (0.0, 0.0)
    ball_plane_height_m: float = BallConfig().radius_m
    camera_id: int = 0

    def __post_init__(self) -> None:
        if self.frame_rate_hz <= 0.0:
            raise ValueError("frame_rate_hz must be positive")
        for name in ("ball_sigma_m", "robot_sigma_m", "yaw_sigma_rad"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")
        for name in ("transport_delay_s", "processing_delay_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")
        for name in ("ball_miss_probability", "robot_miss_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1]")
        if self.camera_height_m <= self.ball_plane_height_m:
            raise ValueError("camera_height_m must lie above ball_plane_height_m")

    @classmethod
    def rc2021(cls, **overrides: Any) -> VisionConfig:
        """ER-Force's RC2021 realism preset (the default), with optional overrides."""
        return replace(cls(), **overrides)

    @classmethod
    def noiseless(cls, **overrides: Any) -> VisionConfig:
        """No noise, no delay, no misses (the projection of a ball in the air remains)."""
        base = cls(
            ball_sigma_m=0.0,
            robot_sigma_m=0.0,
            yaw_sigma_rad=0.0,
            transport_delay_s=0.0,
            processing_delay_s=0.0,
            ball_miss_probability=0.0,
            robot_miss_probability=0.0,
        )
        return replace(base, **overrides)

    @property
    def total_delay_s(self) -> float:
        """Capture to arrival at the host."""
        return self.transport_delay_s + self.processing_delay_s

    @property
    def frame_period_s(self) -> float:
        """Time between camera frames."""
        return 1.0 / self.frame_rate_hz
