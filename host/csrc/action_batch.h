/*
 * Batched action quantisation, hot path (C99): host.action.actions_to_command_rows.
 *
 * Normalised actions (n, ACT_SIZE) float64, C-contiguous, to firmware command rows
 * (n, ACT_ROW) int32 (valid, speed, direction, dribble, rotate_cw, angular_speed,
 * kick_power, kick_mode), the same float64 operations in the same order as the NumPy
 * reference (firmware_model.packet._quantize and the rest of actions_to_command_rows).
 * host/_native.py mirrors act_params with ctypes; act_params_size() and act_constants() let
 * Python check it at load time. Every figure comes from Python (one source of truth).
 */
#ifndef HOST_ACTION_BATCH_H
#define HOST_ACTION_BATCH_H

#include <stddef.h>
#include <stdint.h>

#define ACT_SIZE 6 /* vx, vy, omega, kick, chip, dribble */
#define ACT_ROW 8  /* the firmware's command row (FW_CMD_FIELDS) */
#define ACT_TIE 2  /* the valid column of a row Python is to recompute */

/* The packet's constants, set once by Python. */
typedef struct {
    double speed_max;        /* SPEED_MAX_MM_S */
    double angular_max;      /* ANGULAR_SPEED_MAX_DEG_S */
    double direction_step;   /* DIRECTION_STEP_RAD = 2 pi / 512 */
    double rad_to_deg;       /* 180 / pi, the double np.degrees multiplies by */
    double saturate;         /* packet._SATURATE (m/s, rad/s) */
    double tie_band;         /* packet._TIE_BAND */
    double dribble_max;      /* DRIBBLE_MAX */
    double kick_power_max;   /* KICK_POWER_MAX */
    int64_t direction_steps; /* DIRECTION_STEPS */
    int64_t robot_id_max;    /* ROBOT_ID_MAX */
    int32_t kick_arm;        /* KICK_ARM */
    int32_t kick_chip;       /* KICK_CHIP */
} act_params;

size_t act_params_size(void);

/* ACT_SIZE, ACT_ROW, ACT_TIE, in this order. */
void act_constants(int64_t out[3]);

/* Quantise n = K * m actions (m robots per field, ids (m,) int64) with the action scales
 * max_speed (m/s) and max_angular (rad/s); forced is the kick mode's forced bit or 0.
 *
 * Returns the number of agents whose scaled speed (mm/s) or direction (steps) lies within
 * tie_band of a half-integer; their rows have ACT_TIE in the valid column, and their speed,
 * direction, rotate_cw and angular_speed are to be recomputed by NumPy, whose arctan2 (and
 * perhaps hypot) may differ from libm's in the last bit. Returns -1 for a robot id out of
 * 0..robot_id_max and -2 for a NaN or infinite action entry or scaled velocity (rows are
 * then incomplete; Python raises the reference's error). */
int64_t act_rows(const act_params *p, double max_speed, double max_angular, int32_t forced,
                 int64_t n, int64_t m, const double *actions, const int64_t *ids,
                 int32_t *rows);

#endif
