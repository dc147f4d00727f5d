/*
 * The robot's firmware model, hot path (C99).
 *
 * Mirrors firmware_model/firmware.py (the NumPy backend, which is the reference): the same
 * operations in the same order, so that both backends give the same bits. The structs are
 * mirrored by ctypes in firmware_model/native.py; fw_params_size() and fw_buffers_size()
 * let Python check the layout at load time.
 *
 * Arrays are C-contiguous, robot-major: wheel k of robot i is element 4 * i + k.
 */
#ifndef FIRMWARE_MODEL_FIRMWARE_H
#define FIRMWARE_MODEL_FIRMWARE_H

#include <stddef.h>
#include <stdint.h>

#define FW_WHEELS 4
#define FW_CMD_FIELDS 8 /* valid, speed, direction, dribble, rotate_cw, angular, power, mode */
#define FW_DIRECTION_STEPS 512
#define FW_KICK_LEVELS 256

#define FW_KICK_ARM 4
#define FW_KICK_CHIP 2
#define FW_KICK_FORCED 1

/* Constants derived once from RobotConfig (see Firmware._build_params). */
typedef struct {
    int32_t n_robots;
    int32_t ticks;                  /* firmware ticks per physics step */
    int32_t watchdog_frames;        /* stop after this many consecutive missed frames */
    int32_t min_kick_power;
    int32_t speed_max;              /* wire field maxima, for clamping */
    int32_t angular_speed_max;
    int32_t dribble_max;
    int32_t kick_power_max;
    /* encoder */
    double counts_per_tick_per_mps; /* encoder counts per tick at 1 m/s surface speed */
    double wheel_rad_s_per_count;   /* measured wheel rad/s per count per tick */
    /* PID, duty units */
    double kp;
    double ki_dt;                   /* ki * tick period */
    double kd_rate;                 /* kd * tick rate */
    double kff;
    double integral_limit;
    /* motor */
    double battery_voltage;
    double torque_constant;
    double resistance;
    double friction_torque;         /* k_M * I_0 */
    double current_limit;
    double motor_rad_s_per_mps;     /* gear ratio / wheel radius */
    double force_per_motor_torque;  /* gear ratio * efficiency / wheel radius */
    double traction_limit;          /* mu * m * g / 4 */
    double inv_ticks;
    /* kicker */
    double capacitor_full_v;
    double capacitor_full_v2;
    double charge_v2_per_tick;      /* 2 * P * dt / C: V^2 gained per tick */
    double ready_v;
    /* command module */
    double wheel_matrix[FW_WHEELS][3];
    double inv_wheel_radius;
    double max_wheel_rad_s;
    double mm_to_m;
    double deg_to_rad;
    double dribbler_rad_s_per_level;
    double cos_table[FW_DIRECTION_STEPS];
    double sin_table[FW_DIRECTION_STEPS];
    double straight_speed[FW_KICK_LEVELS];
    double chip_speed[FW_KICK_LEVELS];
} fw_params;

/* Pointers to the caller's arrays; n = n_robots. */
typedef struct {
    /* inputs */
    const double *wheel_speed;      /* (n, 4) measured surface speed, m/s along t_j */
    const uint8_t *ball_sensor;     /* (n,) */
    const int32_t *command;         /* (n, FW_CMD_FIELDS), read by fw_receive */
    /* outputs */
    double *wheel_force;            /* (n, 4) N along t_j, mean over the step's ticks */
    double *kick_speed;             /* (n,) m/s, nonzero only in the step that fired */
    uint8_t *kick_chip;             /* (n,) */
    double *dribbler_speed;         /* (n,) roller rad/s */
    /* state */
    double *setpoint;               /* (n, 4) wheel rad/s */
    double *encoder_fraction;       /* (n, 4) encoder position within a count, [0, 1) */
    double *integral;               /* (n, 4) integral term, duty */
    double *prev_error;             /* (n, 4) wheel rad/s */
    double *duty;                   /* (n, 4) last tick's saturated duty */
    double *current;                /* (n, 4) last tick's motor current, A */
    double *measured;               /* (n, 4) last tick's encoder wheel speed, rad/s */
    double *capacitor_voltage;      /* (n,) V */
    uint8_t *armed;                 /* (n,) */
    uint8_t *chip;                  /* (n,) */
    uint8_t *forced;                /* (n,) */
    int32_t *kick_power;            /* (n,) */
    int32_t *missed;                /* (n,) consecutive missed frames */
} fw_buffers;

size_t fw_params_size(void);
size_t fw_buffers_size(void);

/* One physics step: p->ticks firmware ticks of encoder, PID, motor, traction and kicker. */
void fw_step(const fw_params *p, const fw_buffers *b);

/* One radio frame: communication module (watchdog) and command module. */
void fw_receive(const fw_params *p, const fw_buffers *b);

/*
 * The communication module's sequence check, applied while a frame's commands are staged
 * (Firmware.stage_commands / stage_frames; the NumPy twin is firmware.py's _stage_numpy;
 * envs/csrc/pipeline.c runs it on every field's robots at once).
 * rows: (m, n, FW_CMD_FIELDS) commands of m frames in arrival order; sequence: (m, n) the
 * sequence number (0-65535) of the frame each row came from, or -1 for a row without one
 * (taken unchecked). For each robot the last row taken is written to command (zeros when
 * none: a missed frame for the watchdog); command may be rows itself when m == 1. A
 * sequenced row is stale, not taken and counted in stale[i], when last_sequence[i] >= 0 and
 * (last_sequence[i] - s) mod 65536 < 32768: equal to or behind the sequence in force by less
 * than half the sequence space. Once the watchdog has stopped the robot (missed >=
 * watchdog_frames, missed > 0) any sequence is taken, so that a host that restarts its
 * counter is followed after watchdog_frames frames.
 */
void fw_stage(int32_t n, int32_t m, const int32_t *rows, const int32_t *sequence,
              int32_t *command, int32_t *last_sequence, const int32_t *missed,
              int32_t watchdog_frames, int64_t *stale);

#endif /* FIRMWARE_MODEL_FIRMWARE_H */
