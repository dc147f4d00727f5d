"""The world-state vocabulary, re-exported for the host.

The vocabulary lives in :mod:`classical.world_state` (DESIGN.md: the skills read it and may not
import ``host``); the host's tracker, observation builder and SSL-Vision I/O use it through
this module.
"""

from classical.world_state import (
    BALL_COLUMNS,
    BLUE,
    ROBOT_COLUMNS,
    TEAMS,
    YELLOW,
    BallState,
    BatchWorldArrays,
    Detection,
    RobotState,
    Team,
    WorldArrays,
    WorldState,
    wrap_angle,
    wrap_angles,
)

__all__ = [
    "BALL_COLUMNS",
    "BLUE",
    "BatchWorldArrays",
    "ROBOT_COLUMNS",
    "TEAMS",
    "YELLOW",
    "BallState",
    "Detection",
    "RobotState",
    "Team",
    "WorldArrays",
    "WorldState",
    "wrap_angle",
    "wrap_angles",
]
