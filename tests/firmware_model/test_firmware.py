"""The firmware model: PID step responses, saturation, kicker, dribbler, watchdog, backends."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from firmware_model import kinematics, native
from firmware_model.config import GRAVITY_M_S2, RobotConfig, with_overrides
from firmware_model.firmware import Firmware
from firmware_model.packet import RobotCommand
from firmware_model.params import kick_speed_table
from firmware_model.plant import RigidBodyPlant, WheelBenchPlant

CFG = RobotConfig()
FRAME_STEPS = 10  # physics steps per 1/60 s frame at the default 600 Hz


def _c_available() -> bool:
    try:
        native.load()
    except native.NativeBuildError:
        return False
    return True


C_OK = _c_available()
BACKENDS = ["numpy", pytest.param("c", marks=pytest.mark.skipif(not C_OK, reason="no C build"))]

ARM, CHIP, FORCED = 4, 2, 1


def cmd(**kw) -> RobotCommand:
    return RobotCommand(robot_id=0, **kw)


def drive(fw: Firmware, plant: RigidBodyPlant, seconds: float, commands=None) -> np.ndarray:
    """Close the loop; re-send ``commands`` every frame. Returns the body velocity per step."""
    n = round(seconds / fw.physics_dt)
    out = np.empty((n, *plant.velocity.shape))
    for k in range(n):
        if commands is not None and k % FRAME_STEPS == 0:
            fw.receive(commands)
        fw.wheel_speed[...] = plant.wheel_speeds()
        fw.step()
        plant.step(fw.wheel_force)
        out[k] = plant.velocity
    return out


def rise_time(y: np.ndarray, target: float, dt: float) -> float:
    reached = np.nonzero(y >= 0.9 * target)[0]
    assert reached.size, "never reached 90 %"
    return (reached[0] + 1) * dt


def steady_error(y: np.ndarray, target: float, dt: float) -> float:
    """Mean relative error over the last 0.2 s."""
    tail = y[-round(0.2 / dt) :]
    return abs(tail.mean() - target) / abs(target)


# ------------------------------------------------------------------ construction, binding


def test_ticks_per_step_and_bad_arguments():
    assert Firmware(1, backend="numpy").ticks_per_step == 2
    assert Firmware(1, physics_dt=1 / 1200, backend="numpy").ticks_per_step == 1
    assert Firmware(1, physics_dt=1 / 300, backend="numpy").ticks_per_step == 4
    for dt in (1 / 500, 1 / 2400, 0.0):
        with pytest.raises(ValueError, match="whole number"):
            Firmware(1, physics_dt=dt)
    with pytest.raises(ValueError):
        Firmware(0)
    with pytest.raises(ValueError, match="backend"):
        Firmware(1, backend="fortran")
    with pytest.raises(ValueError, match="chip_fit"):
        Firmware(1, with_overrides(CFG, {"kicker.chip_fit": (0.5, 0.6)}))


@pytest.mark.parametrize("backend", BACKENDS)
def test_bind_shares_memory_without_copies(backend):
    n = 3
    fw = Firmware(n, backend=backend)
    speed = np.zeros(n * 4)  # flat, like MjData.actuator_velocity
    force = np.zeros(n * 4)
    ball = np.zeros(n, dtype=bool)
    fw.bind(wheel_speed=speed, wheel_force=force, ball_sensor=ball)
    assert np.shares_memory(fw.wheel_speed, speed) and fw.wheel_speed.shape == (n, 4)
    assert np.shares_memory(fw.wheel_force, force)
    assert np.shares_memory(fw.ball_sensor, ball)
    fw.commanded_wheel_speed[1] = 10.0
    speed[4:8] = 0.1
    fw.step()
    assert np.all(force[4:8] > 0) and np.all(force[:4] == 0) and np.all(force[8:] == 0)
    np.testing.assert_array_equal(fw.wheel_force, force.reshape(n, 4))
    # normal kick fires when the caller's ball-sensor array says so
    fw.receive([None, cmd(kick_power=255, kick_mode=ARM), None])
    fw.step()
    assert fw.kick_speed[1] == 0.0
    ball[1] = True
    fw.step()
    assert fw.kick_speed[1] > 0.0
    with pytest.raises(AttributeError):
        fw.wheel_force = force  # replace buffers through bind() only


@pytest.mark.parametrize("backend", BACKENDS)
def test_bind_command_buffer_is_what_receive_reads(backend):
    fw = Firmware(2, backend=backend)
    rows = np.zeros((2, 8), dtype=np.int32)
    fw.bind(command=rows)
    rows[1] = [1, 1000, 0, 0, 0, 0, 0, 0]  # robot 1: 1 m/s forward; robot 0: no command
    fw.receive_staged()
    assert np.all(fw.commanded_wheel_speed[0] == 0) and np.any(fw.commanded_wheel_speed[1] != 0)
    fw.stage_commands([cmd(speed=500), None])  # stage_commands writes into the bound rows
    assert rows[0, :2].tolist() == [1, 500] and rows[1, 0] == 0
    with pytest.raises(ValueError, match="command"):
        fw.bind(command=np.zeros((2, 8), dtype=np.int64))
    with pytest.raises(ValueError, match="command"):
        fw.bind(command=np.zeros((3, 8), dtype=np.int32))


def test_bind_validation():
    fw = Firmware(2, backend="numpy")
    good = np.zeros((2, 4))
    bad = {
        "a list": [0.0] * 8,
        "float32": np.zeros(8, dtype=np.float32),
        "wrong shape": np.zeros(6),
        "not contiguous": np.zeros((2, 8))[:, ::2],
    }
    for arr in bad.values():
        with pytest.raises(ValueError):
            fw.bind(wheel_speed=arr)
        with pytest.raises(ValueError):
            fw.bind(wheel_force=arr)
    read_only = np.zeros(8)
    read_only.setflags(write=False)
    with pytest.raises(ValueError, match="writeable"):
        fw.bind(wheel_force=read_only)
    fw.bind(wheel_speed=read_only)  # inputs may be read-only
    with pytest.raises(ValueError):
        fw.bind(ball_sensor=np.zeros(2, dtype=np.float64))
    with pytest.raises(ValueError):
        fw.bind(wheel_speed=good, wheel_force=np.zeros(3))  # nothing bound on error
    assert not np.shares_memory(fw.wheel_speed, good)
    with pytest.raises(ValueError, match="expected 2 commands"):
        fw.receive([None])


def test_auto_falls_back_to_numpy_with_a_warning(monkeypatch):
    def broken():
        raise native.NativeBuildError("no compiler here")

    monkeypatch.setattr(native, "load", broken)
    with pytest.warns(RuntimeWarning, match="NumPy backend"):
        fw = Firmware(2, backend="auto")
    assert fw.backend == "numpy"
    with pytest.raises(native.NativeBuildError):
        Firmware(2, backend="c")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Firmware(2, backend="numpy").backend == "numpy"


@pytest.mark.skipif(not C_OK, reason="no C build")
def test_native_library_is_cached_by_source_hash():
    path = native.library_path()
    assert path.is_file() and path.name == f"firmware_{native.FIRMWARE.digest()}.so"
    assert native.load() is native.load()


# ------------------------------------------------------------------ C and NumPy agree


@pytest.mark.skipif(not C_OK, reason="no C build")
@pytest.mark.parametrize(("physics_dt", "steps"), [(1 / 600, 3000), (1 / 240, 600)])
def test_c_and_numpy_agree_on_random_inputs(physics_dt, steps):
    n = 12
    rng = np.random.default_rng(1234)
    fws = [Firmware(n, physics_dt=physics_dt, backend=b) for b in ("c", "numpy")]
    frame_steps = round(1 / 60 / physics_dt)
    state = [
        "wheel_force",
        "kick_speed",
        "kick_chip",
        "dribbler_speed",
        "commanded_wheel_speed",
        "capacitor_voltage",
        "duty",
        "motor_current",
        "measured_wheel_speed",
        "integral",
        "kicker_armed",
        "missed_frames",
    ]
    kicks = 0
    worst = 0.0
    speed = rng.normal(0.0, 1.5, (n, 4))
    for k in range(steps):
        if k % frame_steps == 0:
            commands = [
                None
                if rng.random() < 0.3
                else RobotCommand(
                    robot_id=int(rng.integers(16)),
                    speed=int(rng.integers(4096)),
                    direction=int(rng.integers(512)),
                    dribble=int(rng.integers(16)),
                    rotate_cw=int(rng.integers(2)),
                    angular_speed=int(rng.integers(2048)),
                    kick_power=int(rng.integers(256)),
                    kick_mode=int(rng.integers(8)),
                )
                for _ in range(n)
            ]
            for fw in fws:
                fw.receive(commands)
            if k % (20 * frame_steps) == 0:
                fws[0].capacitor_voltage[:] = fws[1].capacitor_voltage[:] = rng.uniform(150, 200, n)
        speed = speed + rng.normal(0.0, 0.05, (n, 4))  # a random walk, as a real robot
        ball = (rng.random(n) < 0.2).astype(np.uint8)
        for fw in fws:
            fw.wheel_speed[...] = speed
            fw.ball_sensor[...] = ball
            fw.step()
        for name in state:
            c, ref = getattr(fws[0], name), getattr(fws[1], name)
            diff = np.max(np.abs(c.astype(np.float64) - ref))
            assert diff <= 1e-9, f"{name} differs by {diff} at step {k}"
            worst = max(worst, diff)
        kicks += int(np.count_nonzero(fws[1].kick_speed))
    assert worst == 0.0  # in fact bit for bit, the same operations in the same order
    assert kicks > steps // 150  # the kicker paths were exercised
    assert np.any(np.abs(fws[1].duty) == 1.0) and np.any(np.abs(fws[1].duty) < 1.0)


# ------------------------------------------------------------------ motor control


@pytest.mark.parametrize("backend", BACKENDS)
def test_step_response_1_m_s_forward(backend):
    fw = Firmware(1, backend=backend)
    plant = RigidBodyPlant(1, dt=fw.physics_dt)
    v = drive(fw, plant, 1.5, [cmd(speed=1000)])
    dt = fw.physics_dt
    t90 = rise_time(v[:, 0, 0], 1.0, dt)
    assert 0.1 < t90 < 0.25  # measured 0.19 s, traction limited (about 5 m/s^2)
    assert steady_error(v[:, 0, 0], 1.0, dt) < 0.01
    assert v[:, 0, 0].max() < 1.02  # anti-windup: no overshoot to speak of
    assert np.abs(v[-round(0.5 / dt) :, 0, 1:]).max() < 0.01  # straight, no spin
    # the wheels themselves track their set-points too
    s = plant.wheel_speeds()[0] / CFG.geometry.wheel_radius_m
    np.testing.assert_allclose(s, fw.commanded_wheel_speed[0], rtol=0.01)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pure_wheel_step_spin(backend):
    """All four wheels stepped to 20 rad/s by set-point: the robot spins in place."""
    fw = Firmware(1, backend=backend)
    plant = RigidBodyPlant(1, dt=fw.physics_dt)
    fw.commanded_wheel_speed[:] = 20.0
    v = drive(fw, plant, 1.5)
    wheel = v[:, 0, 2] * CFG.geometry.wheel_distance_m / CFG.geometry.wheel_radius_m
    dt = fw.physics_dt
    assert rise_time(wheel, 20.0, dt) < 0.1  # measured 0.065 s
    assert steady_error(wheel, 20.0, dt) < 0.01
    assert np.abs(v[-1, 0, :2]).max() < 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_lifted_wheel_step(backend):
    """A wheel off the ground (rotor inertia only, no traction limit): the bare PID loop."""
    cfg = with_overrides(CFG, {"traction.friction_coefficient": 1e3})
    fw = Firmware(1, cfg, backend=backend)
    bench = WheelBenchPlant(1, cfg, fw.physics_dt)
    fw.commanded_wheel_speed[0] = [40.0, -40.0, 0.0, 10.0]
    n = round(1.2 / fw.physics_dt)
    w = np.empty((n, 4))
    for k in range(n):
        fw.wheel_speed[...] = bench.speed
        fw.step()
        bench.step(fw.wheel_force)
        w[k] = bench.speed[0] / cfg.geometry.wheel_radius_m
    dt = fw.physics_dt
    assert rise_time(w[:, 0], 40.0, dt) < 0.01  # measured 5 ms
    assert rise_time(-w[:, 1], 40.0, dt) < 0.01
    assert w[:, 0].max() < 40.0 * 1.05
    for j, target in ((0, 40.0), (1, -40.0), (3, 10.0)):
        assert steady_error(w[:, j], target, dt) < 0.01
    assert np.abs(w[-100:, 2]).max() < 0.5  # held at rest within a count or so


@pytest.mark.parametrize("backend", BACKENDS)
def test_large_setpoint_saturates_at_battery_voltage(backend):
    cfg = with_overrides(CFG, {"traction.friction_coefficient": 1e3})
    fw = Firmware(2, cfg, backend=backend)
    bench = WheelBenchPlant(2, cfg, fw.physics_dt)
    fw.commanded_wheel_speed[0] = 1e4
    fw.commanded_wheel_speed[1] = -1e4
    for _ in range(600):
        fw.wheel_speed[...] = bench.speed
        fw.step()
        bench.step(fw.wheel_force)
    vb = cfg.motor.battery_voltage_v
    np.testing.assert_array_equal(fw.duty[0], 1.0)
    np.testing.assert_array_equal(fw.duty[1], -1.0)
    np.testing.assert_allclose(fw.motor_voltage[0], vb)
    np.testing.assert_allclose(fw.motor_voltage[1], -vb)
    # and the wheels settle near the unloaded speed at battery voltage
    m = cfg.motor
    no_load = (vb - m.resistance_ohm * m.no_load_current_a) / m.torque_constant_nm_a
    wheel = bench.speed / cfg.geometry.wheel_radius_m * m.gear_ratio
    np.testing.assert_allclose(np.abs(wheel), no_load, rtol=0.02)
    assert np.all(np.abs(fw.integral) <= cfg.pid.integral_limit)


@pytest.mark.parametrize("backend", BACKENDS)
def test_current_and_traction_limits(backend):
    fw = Firmware(1, backend=backend)
    fw.commanded_wheel_speed[:] = 100.0
    fw.step()  # from rest: duty 1, current would be 19.6 A, force 70 N
    np.testing.assert_array_equal(fw.duty, 1.0)
    np.testing.assert_array_equal(fw.motor_current, CFG.motor.current_limit_a)
    g = CFG.geometry
    limit = CFG.traction.friction_coefficient * g.mass_kg * GRAVITY_M_S2 / 4
    assert fw.traction_limit == pytest.approx(limit)
    np.testing.assert_allclose(fw.wheel_force, limit)
    # the integral does not wind up while saturated
    for _ in range(100):
        fw.step()
    np.testing.assert_array_equal(fw.integral, 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_robot_reaches_2_m_s(backend):
    fw = Firmware(1, backend=backend)
    plant = RigidBodyPlant(1, dt=fw.physics_dt)
    v = drive(fw, plant, 1.5, [cmd(speed=2000, direction=128)])  # to the left
    dt = fw.physics_dt
    assert rise_time(v[:, 0, 1], 2.0, dt) < 0.5  # measured 0.38 s
    assert steady_error(v[:, 0, 1], 2.0, dt) < 0.01
    assert np.abs(v[-round(0.2 / dt) :, 0, 0]).max() < 0.01  # no sideways drift
    assert np.abs(v[-round(0.2 / dt) :, 0, 2]).max() < 0.05  # rad/s: encoder ripple only
    assert 2.3 < np.hypot(*plant.pose[0, :2]) < 2.7  # it travelled


@pytest.mark.parametrize("backend", BACKENDS)
def test_encoder_quantisation(backend):
    fw = Firmware(1, physics_dt=1 / 1200, backend=backend)  # one tick per step: see them all
    res = 2 * math.pi / CFG.pid.encoder_counts_per_rev / CFG.motor.gear_ratio * CFG.pid.rate_hz
    fw.wheel_speed[:] = [0.5, -0.5, 0.01, 0.0]
    measured = []
    for _ in range(1200):
        fw.step()
        measured.append(fw.measured_wheel_speed[0].copy())
    measured = np.array(measured)
    counts = measured / res
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)  # whole counts per tick
    true = np.array([0.5, -0.5, 0.01, 0.0]) / CFG.geometry.wheel_radius_m
    np.testing.assert_allclose(measured.mean(0), true, atol=2 * res / 1200)
    assert len(np.unique(measured[:, 0])) == 2  # 0.5 m/s is between two counts per tick


# ------------------------------------------------------------------ command module


@pytest.mark.parametrize("backend", BACKENDS)
def test_command_module_setpoints_and_scaling(backend):
    fw = Firmware(3, backend=backend)
    fw.receive(
        [
            cmd(speed=1000, direction=64, angular_speed=90, rotate_cw=1),
            cmd(speed=4095, direction=40, angular_speed=2047),
            cmd(speed=0, dribble=15),
        ]
    )
    vx, vy, w = math.cos(math.pi / 4), math.sin(math.pi / 4), -math.pi / 2
    expected = kinematics.wheel_speeds(vx, vy, w) / CFG.geometry.wheel_radius_m
    np.testing.assert_allclose(fw.commanded_wheel_speed[0], expected, rtol=1e-12)
    raw = kinematics.wheel_setpoints(*kinematics.command_body_velocity(4095, 40, 2047, 0))
    sp = fw.commanded_wheel_speed[1]
    assert np.abs(sp).max() == pytest.approx(fw.max_wheel_speed)
    np.testing.assert_allclose(sp / np.abs(sp).max(), raw / np.abs(raw).max())
    np.testing.assert_array_equal(fw.commanded_wheel_speed[2], 0.0)
    np.testing.assert_allclose(fw.dribbler_speed, [0.0, 0.0, CFG.dribbler.max_roller_speed_rad_s])


@pytest.mark.parametrize("backend", BACKENDS)
def test_dribbler_levels(backend):
    fw = Firmware(16, backend=backend)
    fw.receive([cmd(dribble=level) for level in range(16)])
    np.testing.assert_allclose(
        fw.dribbler_speed, np.arange(16) / 15 * CFG.dribbler.max_roller_speed_rad_s
    )


# ------------------------------------------------------------------ communication module


@pytest.mark.parametrize("backend", BACKENDS)
def test_watchdog_keeps_last_command_then_stops(backend):
    n_frames = CFG.communication.watchdog_frames
    fw = Firmware(1, backend=backend)
    plant = RigidBodyPlant(1, dt=fw.physics_dt)
    go = [cmd(speed=1000, dribble=10, kick_power=100, kick_mode=ARM)]
    drive(fw, plant, 1.0, go)
    held = fw.commanded_wheel_speed.copy()
    assert plant.velocity[0, 0] == pytest.approx(1.0, rel=0.01)
    for missed in range(1, n_frames):
        v = drive(fw, plant, 1 / 60, [None])
        assert fw.missed_frames[0] == missed
        np.testing.assert_array_equal(fw.commanded_wheel_speed, held)  # last command kept
        assert fw.kicker_armed[0] == 1 and fw.dribbler_speed[0] > 0
        assert v[-1, 0, 0] == pytest.approx(1.0, rel=0.01)
    fw.receive([None])  # the n-th consecutive miss
    np.testing.assert_array_equal(fw.commanded_wheel_speed, 0.0)
    assert fw.kicker_armed[0] == 0 and fw.dribbler_speed[0] == 0.0
    v = drive(fw, plant, 0.5, [None])
    assert abs(v[-1, 0, 0]) < 0.01  # stopped
    fw.receive(go)  # a valid command revives it
    assert fw.missed_frames[0] == 0
    np.testing.assert_array_equal(fw.commanded_wheel_speed, held)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_valid_command_resets_the_watchdog(backend):
    n_frames = CFG.communication.watchdog_frames
    fw = Firmware(2, backend=backend)
    go = cmd(speed=500)
    fw.receive([go, go])
    for _ in range(3 * n_frames):
        for _ in range(n_frames - 1):
            fw.receive([None, None])
        fw.receive([go, None])
    assert np.all(fw.commanded_wheel_speed[0] != 0)  # robot 0 never tripped
    np.testing.assert_array_equal(fw.commanded_wheel_speed[1], 0.0)
    assert fw.missed_frames[1] == n_frames  # capped


# ------------------------------------------------------------------ kicker


def fire_all_powers(backend: str, mode: int) -> Firmware:
    """256 robots, robot i forced-kicks at power i, capacitors full."""
    fw = Firmware(256, backend=backend)
    fw.receive([cmd(kick_power=p, kick_mode=mode) for p in range(256)])
    fw.step()
    return fw


@pytest.mark.parametrize("backend", BACKENDS)
def test_straight_kick_speed_monotonic_up_to_8_m_s(backend):
    fw = fire_all_powers(backend, ARM | FORCED)
    v = fw.kick_speed
    assert v[0] == 0.0  # below min_kick_power: no kick
    assert np.all(np.diff(v[1:]) > 0)
    assert v[255] == pytest.approx(8.0, rel=0.05)
    assert np.all(fw.kick_chip == 0)
    assert np.all(fw.capacitor_voltage[1:] < 0.05 * CFG.kicker.full_voltage_v)  # emptied
    assert fw.capacitor_voltage[0] == CFG.kicker.full_voltage_v  # power 0 never fired
    fw.step()
    np.testing.assert_array_equal(fw.kick_speed, 0.0)  # nonzero only in the firing step


@pytest.mark.parametrize("backend", BACKENDS)
def test_chip_kick_distance_tops_out_near_4_m(backend):
    fw = fire_all_powers(backend, ARM | CHIP | FORCED)
    v = fw.kick_speed
    angle = math.radians(CFG.kicker.chip_angle_deg)
    distance = v**2 * math.sin(2 * angle) / GRAVITY_M_S2
    assert distance[255] == pytest.approx(4.0, rel=0.05)
    assert np.all(np.diff(distance[1:]) > 0)
    p = np.arange(256) / 255
    a, b = CFG.kicker.chip_fit
    np.testing.assert_allclose(distance[1:], (4.0 * (a * p + b * p**2))[1:], rtol=1e-12)
    np.testing.assert_array_equal(fw.kick_chip[1:], 1)
    straight, chip = kick_speed_table()
    np.testing.assert_allclose(v[1:], chip[1:])
    assert np.all(np.diff(straight) > 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_kick_while_charging(backend):
    k = CFG.kicker
    fw = Firmware(1, backend=backend)
    arm = [cmd(kick_power=255, kick_mode=ARM | FORCED)]
    kick_times = []
    n = round(4.5 / fw.physics_dt)
    for step in range(n):
        if step % FRAME_STEPS == 0:
            fw.receive(arm)  # the host keeps asking for a kick, every frame
        fw.step()
        if fw.kick_speed[0] > 0:
            kick_times.append((step + 1) * fw.physics_dt)
    assert len(kick_times) == 3
    assert kick_times[0] <= fw.physics_dt  # full at start: fires at once
    recharge = k.ready_fraction**2 * k.charge_time_s  # constant power: E ~ V^2
    frame = 1 / 60
    for gap in np.diff(kick_times):
        assert recharge <= gap <= recharge + frame + fw.physics_dt
        assert 1.5 < gap < 2.1  # "about 2 s"


@pytest.mark.parametrize("backend", BACKENDS)
def test_charging_time_is_about_2_s(backend):
    k = CFG.kicker
    fw = Firmware(1, backend=backend)
    fw.reset(capacitor_full=False)
    assert fw.capacitor_voltage[0] == 0.0
    voltage = []
    for _ in range(round(2.5 / fw.physics_dt)):
        fw.step()
        voltage.append(fw.capacitor_voltage[0])
    voltage = np.array(voltage)
    full = np.nonzero(voltage >= k.full_voltage_v)[0][0]
    assert (full + 1) * fw.physics_dt == pytest.approx(k.charge_time_s, abs=1.5 * fw.physics_dt)
    assert voltage.max() == k.full_voltage_v
    # constant power: stored energy grows linearly
    energy = 0.5 * k.capacitance_f * voltage[: full - 1] ** 2
    t = (np.arange(full - 1) + 1) * fw.physics_dt
    np.testing.assert_allclose(energy, k.charge_power_w * t, rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_normal_waits_for_ball_forced_fires_at_once(backend):
    fw = Firmware(2, backend=backend)
    fw.receive([cmd(kick_power=200, kick_mode=ARM), cmd(kick_power=200, kick_mode=ARM | FORCED)])
    fw.step()
    assert fw.kick_speed[0] == 0.0 and fw.kick_speed[1] > 0.0
    for _ in range(300):
        fw.step()
        assert fw.kick_speed[0] == 0.0
    assert fw.kicker_armed[0] == 1
    fw.ball_sensor[0] = 1
    fw.step()
    assert fw.kick_speed[0] == pytest.approx(fw.kick_speed.max())
    assert fw.kick_speed[0] == pytest.approx(8.0 * 200 / 255)


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_kick_per_command(backend):
    fw = Firmware(1, backend=backend)
    fw.ball_sensor[0] = 1
    fw.receive([cmd(kick_power=100, kick_mode=ARM)])
    fw.step()
    assert fw.kick_speed[0] > 0
    kicks = 0
    for step in range(round(3.0 / fw.physics_dt)):
        if step % FRAME_STEPS == 0:
            fw.receive([None])  # the command is held, not repeated
        fw.step()
        kicks += fw.kick_speed[0] > 0
    assert kicks == 0 and fw.capacitor_voltage[0] == CFG.kicker.full_voltage_v
    fw.receive([cmd(kick_power=100, kick_mode=ARM)])  # a new arming command
    fw.step()
    assert fw.kick_speed[0] > 0
    fw.receive([cmd(kick_power=100, kick_mode=ARM)])
    fw.receive([cmd(kick_power=100, kick_mode=CHIP | FORCED)])  # arm bit clear: disarm
    assert fw.kicker_armed[0] == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_reset(backend):
    fw = Firmware(3, backend=backend)
    fw.receive([cmd(speed=1000, dribble=5, kick_power=9, kick_mode=ARM | FORCED)] * 3)
    r = CFG.geometry.wheel_radius_m
    fw.wheel_speed[:] = fw.commanded_wheel_speed * r * 1.01  # near the set-points
    for _ in range(5):
        fw.step()
    inputs = fw.wheel_speed.copy()
    fw.reset([1], capacitor_full=False)
    assert fw.capacitor_voltage[1] == 0.0 and fw.capacitor_voltage[0] > 0.0
    for name in ("commanded_wheel_speed", "wheel_force", "integral", "duty"):
        np.testing.assert_array_equal(getattr(fw, name)[1], 0.0)
        assert np.any(getattr(fw, name)[0] != 0.0)
    fw.reset()
    np.testing.assert_array_equal(fw.capacitor_voltage, CFG.kicker.full_voltage_v)
    np.testing.assert_array_equal(fw.dribbler_speed, 0.0)
    np.testing.assert_array_equal(fw.wheel_speed, inputs)  # inputs untouched
