"""The frame loop on a one-field Core: the C backend (envs/csrc/frame.c) against the Python
reference in every piece of state (physics, firmware, ball model), episodes with kicks,
chips and dribbler holds, across randomised rebuilds; delivery timing, the watchdog,
kicks, chips and the dribbler in both backends; the ball sensor's scalar and vectorised
forms; the firmware's staged receive; the frame library's cache."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from envs import _frame_native
from envs.ball import BallPhysics, ball_sensor
from envs.core import Core, RandomizationConfig, SimConfig
from envs.scene import World
from envs.vision import VisionConfig
from firmware_model.config import RadioConfig, RobotConfig, radio_preset
from firmware_model.firmware import Firmware
from firmware_model.native import Buffers, Params
from firmware_model.packet import KICK_ARM, KICK_CHIP, KICK_FORCED, RobotCommand
from host.action import command_to_row
from tests.native import needs_c

BACKENDS = ["python", pytest.param("c", marks=needs_c)]
MODES = (KICK_ARM, KICK_ARM | KICK_CHIP, KICK_ARM | KICK_FORCED, KICK_ARM | KICK_FORCED | KICK_CHIP)
# lossy, late and jittery enough that frames arrive at varying steps, late or not at all
RADIO = dataclasses.replace(
    radio_preset("noisy"), loss_probability=0.1, latency_ms=12.0, jitter_ms=8.0
)
FAST_KICKER = dataclasses.replace(RobotConfig().kicker, charge_time_s=0.25)
ROBOT = dataclasses.replace(RobotConfig(), kicker=FAST_KICKER)


def chase(core: Core, rng: np.random.Generator) -> np.ndarray:
    """(1, n, 8) command rows: every robot drives at the ball and turns to face it, with
    random dribbling and kicks."""
    s = core.true_state().field(0)
    out = []
    for k, rid in enumerate(core.robot_ids):
        x, y, yaw = s.robots[k, :3]
        dx, dy = s.ball[0] - x, s.ball[1] - y
        err = (math.atan2(dy, dx) - yaw + math.pi) % (2 * math.pi) - math.pi
        dist = math.hypot(dx, dy)
        kick = rng.random() < 0.5
        speed = min(2500.0, 300.0 + dist * 2500.0) * rng.uniform(0.7, 1.3)
        if abs(err) > 0.3:  # face the ball first
            speed *= 0.2
        cmd = RobotCommand(
            robot_id=int(rid),
            speed=int(speed),
            direction=round(err / (2 * math.pi) * 512) % 512,
            dribble=int(rng.integers(1, 16)) if rng.random() < 0.5 else 0,
            rotate_cw=int(err < 0),
            angular_speed=int(min(720.0, abs(math.degrees(err)) * 4.0)),
            kick_power=int(rng.integers(0, 120)) if kick else 0,
            kick_mode=int(MODES[rng.integers(0, len(MODES))]) if kick else 0,
        )
        out.append(command_to_row(cmd))
    return np.array([out], dtype=np.int32)


def snapshot(core: Core) -> np.ndarray:
    """Field 0's physics, firmware and ball-model state as one vector."""
    f = core.fields[0]
    d, fw, st = f.data, f.firmware, f.ball.state
    return np.concatenate(
        [
            d.qpos,
            d.qvel,
            d.ctrl,
            d.xfrc_applied.ravel(),
            fw.commanded_wheel_speed.ravel(),
            fw.integral.ravel(),
            fw.measured_wheel_speed.ravel(),
            fw.capacitor_voltage,
            fw.kicker_armed,
            fw.missed_frames,
            fw.ball_sensor,
            fw.dribbler_speed,
            [st.v_switch, st.ex, st.ey, st.hops, st.in_flight, st.n_held, core.t[0]],
        ]
    )


def episode(backend: str, n_blue: int, n_yellow: int, seed: int, frames: int) -> dict:
    cfg = SimConfig(n_blue=n_blue, n_yellow=n_yellow, robot=ROBOT, radio=RADIO)
    core = Core(cfg, 1, np.random.default_rng(seed), backend=backend)
    assert core.backend == backend
    rng = np.random.default_rng(seed)
    n = n_blue + n_yellow
    poses = np.column_stack(
        [rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-3.0, 3.0, n)]
    )
    ball_v = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0)
    core.reset([0], poses[None], np.zeros((1, 2)), np.array([ball_v]))
    cmd_rng = np.random.default_rng(seed + 1000)
    states, kicks, phases, touches, held = [], [], [], [], 0
    ball = core.fields[0].ball
    for f in range(frames):
        core.step(chase(core, cmd_rng))
        states.append(snapshot(core))
        kicks += [(f, *k[1:]) for k in core.kicks]
        phases.append(ball.phase)
        touches.append(core.touch_order[0])
        held += ball.state.n_held > 0
    return {
        "states": np.array(states),
        "kicks": kicks,
        "phases": phases,
        "touches": touches,
        "held": held,
        "world": core.world_state().robots,
        "warnings": core.warnings(),
    }


@needs_c
@pytest.mark.parametrize(("n_blue", "n_yellow"), [(1, 0), (3, 3)])
def test_c_and_python_backends_give_the_same_episodes(n_blue, n_yellow) -> None:
    """Every piece of state, every kick and touch, bit for bit, under a lossy, jittery
    radio with bit errors."""
    kicks = chips = held = air = 0
    for seed in range(3):
        ref = episode("python", n_blue, n_yellow, seed, frames=300)
        fast = episode("c", n_blue, n_yellow, seed, frames=300)
        np.testing.assert_array_equal(fast["states"], ref["states"])
        assert fast["kicks"] == ref["kicks"]  # frame, robot, t, speed, chip
        assert fast["phases"] == ref["phases"]
        assert fast["touches"] == ref["touches"]
        assert fast["held"] == ref["held"]
        np.testing.assert_array_equal(fast["world"], ref["world"])
        assert fast["warnings"] == ref["warnings"] == {}
        kicks += len(ref["kicks"])
        chips += sum(k[4] for k in ref["kicks"])
        held += ref["held"]
        air += ref["phases"].count("air")
    # the episodes exercised what the loop does: kicks, chips (flights), dribbler holds
    assert kicks >= 3 and chips >= 1 and held >= 10 and air >= 10


@needs_c
def test_backends_agree_across_domain_randomised_rebuilds() -> None:
    """Each randomised reset rebuilds the field's world; the C loop follows the new one."""
    cfg = SimConfig(n_blue=2, n_yellow=1, robot=ROBOT, randomization=RandomizationConfig.typical())
    runs = {}
    for backend in ("python", "c"):
        core = Core(cfg, 1, np.random.default_rng(3), backend=backend)
        rng = np.random.default_rng(7)
        cmd_rng = np.random.default_rng(8)
        states, models = [], set()
        for _ in range(3):
            poses = np.column_stack([rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), np.zeros(3)])
            core.reset([0], poses[None], np.zeros((1, 2)), np.array([[0.3, -0.2, 0.0]]), rngs=[rng])
            models.add(id(core.fields[0].model))
            for _ in range(60):
                core.step(chase(core, cmd_rng))
                states.append(snapshot(core))
        assert len(models) == 3  # rebuilt at every reset
        runs[backend] = np.array(states)
    np.testing.assert_array_equal(runs["c"], runs["python"])


def scene(backend: str, radio: RadioConfig | None = None) -> Core:
    cfg = SimConfig(n_blue=1, vision=VisionConfig.noiseless(), radio=radio or radio_preset("ideal"))
    return Core(cfg, 1, backend=backend)


def reset(core: Core, ball: tuple[float, float]) -> None:
    core.reset([0], np.zeros((1, 1, 3)), np.array([ball]))


def step(core: Core, cmd: RobotCommand) -> None:
    core.step(np.array([[command_to_row(cmd)]], dtype=np.int32))


def at_the_kicker(core: Core) -> tuple[float, float]:
    cfg = core.config
    return (cfg.robot.geometry.front_distance_m + cfg.ball.radius_m + 1e-3, 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("latency_ms", [0.0, 2.0, 5.0, 9.9, 16.0, 17.0, 30.0])
def test_command_takes_effect_at_the_first_step_after_arrival(backend, latency_ms) -> None:
    """A forced kick fires in the first physics step at or after its command's arrival."""
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), latency_ms=latency_ms))
    reset(core, at_the_kicker(core))
    t_send = float(core.t[0])
    step(core, RobotCommand(robot_id=0, kick_power=200, kick_mode=KICK_ARM | KICK_FORCED))
    events = list(core.kicks)
    for _ in range(3):
        if events:
            break
        step(core, RobotCommand(robot_id=0))
        events = list(core.kicks)
    assert len(events) == 1
    field, robot, t_kick, speed, chip = events[0]
    t_arrival = t_send + latency_ms / 1000.0
    assert field == 0 and robot == 0 and not chip and speed > 0
    assert t_arrival - 1e-12 <= t_kick < t_arrival + core.dt - 1e-12
    assert core.touches[0, 0]  # a kick that hits the ball is a touch


@pytest.mark.parametrize("backend", BACKENDS)
def test_frames_that_never_arrive_trip_the_watchdog(backend) -> None:
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), loss_probability=1.0))
    reset(core, (1.0, 1.0))
    fw = core.fields[0].firmware
    assert fw.missed_frames[0] == 4  # the warm-up's frames, all lost
    for _ in range(8):
        step(core, RobotCommand(robot_id=0, speed=1000))
    assert fw.missed_frames[0] == 6  # the watchdog's length, pinned: 6 frames
    assert np.all(fw.commanded_wheel_speed == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_late_frames_keep_the_watchdog_quiet(backend) -> None:
    """With 25 ms latency each frame lands in the next one: nothing is missed."""
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), latency_ms=25.0))
    reset(core, (1.0, 1.0))
    for _ in range(30):
        step(core, RobotCommand(robot_id=0, speed=1000))
        assert core.fields[0].firmware.missed_frames[0] == 0
    assert core.true_state().robots[0, 0, 3] == pytest.approx(1.0, rel=0.05)


@pytest.mark.parametrize("backend", BACKENDS)
def test_forced_kick_without_ball_fires_and_moves_nothing(backend) -> None:
    core = scene(backend)
    reset(core, (1.0, 1.0))
    step(core, RobotCommand(robot_id=0, kick_power=255, kick_mode=KICK_ARM | KICK_FORCED))
    assert core.kicks == [] and not core.kicked[0] and not core.touches.any()
    assert core.fields[0].firmware.capacitor_voltage[0] < 100.0
    assert np.hypot(*core.true_state().ball[0, 3:5]) < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_chip_flies_bounces_and_rolls(backend) -> None:
    core = scene(backend)
    reset(core, at_the_kicker(core))
    ball = core.fields[0].ball
    step(
        core, RobotCommand(robot_id=0, kick_power=255, kick_mode=KICK_ARM | KICK_FORCED | KICK_CHIP)
    )
    assert len(core.kicks) == 1 and core.kicks[0][4] is True and core.kicked[0]
    assert ball.phase == "air"
    hops = []
    for _ in range(150):
        step(core, RobotCommand(robot_id=0))
        hops.append(ball.hops)
    assert max(hops) >= 1  # it bounced
    assert ball.phase in ("rolling", "rest") and ball.on_ground(core.fields[0].data)


@pytest.mark.parametrize("backend", BACKENDS)
def test_dribbler_keeps_the_ball_while_the_robot_turns(backend) -> None:
    core = scene(backend)
    reset(core, at_the_kicker(core))
    for _ in range(60):
        step(core, RobotCommand(robot_id=0, dribble=15, angular_speed=90))
        assert core.touches[0, 0]  # held: in contact every frame
    assert core.fields[0].ball.held_by == [0]
    s = core.true_state()
    yaw = s.robots[0, 0, 2]
    rel = s.ball[0, :2] - s.robots[0, 0, :2]
    along = math.cos(yaw) * rel[0] + math.sin(yaw) * rel[1]
    g, r = core.config.robot.geometry, core.config.ball.radius_m
    assert abs(yaw) > 0.5  # it turned
    assert g.front_distance_m <= along <= g.front_distance_m + r + 0.01


@needs_c
def test_library_is_cached_by_source_hash() -> None:
    path = _frame_native.library_path()
    assert path.is_file() and path.name.startswith("frame_")
    assert _frame_native.load() is _frame_native.load()
    assert Core(SimConfig()).backend == "c"  # auto picks C where it builds


def test_scalar_ball_sensor_matches_the_vectorised_one() -> None:
    """BallPhysics.sensor (scalar, as in frame.c) agrees with ball_sensor (NumPy)."""
    w = World(3, 3)
    d = w.make_data()
    ball = BallPhysics(w)
    g, r = w.robot_config.geometry, w.ball_config.radius_m
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(300):
        poses = np.column_stack(
            [rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.3, 0.3, 6), rng.uniform(-4, 4, 6)]
        )
        w.robot_qpos(d)[:] = poses
        k = int(rng.integers(0, 6))
        yaw = poses[k, 2]
        along = rng.uniform(g.front_distance_m - 0.01, g.front_distance_m + r + 0.02)
        across = rng.uniform(-1.2, 1.2) * g.front_half_width_m
        z = r + rng.choice([0.0, 0.5 * w.ball_config.ground_tolerance_m, 0.01])
        x = poses[k, 0] + along * math.cos(yaw) - across * math.sin(yaw)
        y = poses[k, 1] + along * math.sin(yaw) + across * math.cos(yaw)
        w.set_ball(d, (x, y, z))
        expected = ball_sensor(poses[:, :2], poses[:, 2], (x, y, z), g, w.ball_config)
        out = np.full(6, 7, dtype=np.uint8)
        np.testing.assert_array_equal(ball.sensor(d, out), expected)
        np.testing.assert_array_equal(out, expected)
        seen += int(expected[k])
    assert 50 < seen < 250  # both outcomes were exercised


def test_staged_receive_equals_receive() -> None:
    cmds = [
        RobotCommand(robot_id=0, speed=1200, direction=40, dribble=7, kick_power=90, kick_mode=4),
        None,
        RobotCommand(robot_id=2, angular_speed=300, rotate_cw=1, kick_mode=KICK_ARM | KICK_CHIP),
    ]
    a, b = Firmware(3), Firmware(3)
    a.receive(cmds)
    b.stage_commands(cmds)
    assert not b.commanded_wheel_speed.any()  # staged, not yet received
    b.receive_staged()
    for name in ("commanded_wheel_speed", "dribbler_speed", "kicker_armed", "missed_frames"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    params, buffers = b.native_structs
    assert Params.from_address(params).n_robots == 3
    assert Buffers.from_address(buffers).setpoint == b.commanded_wheel_speed.ctypes.data
