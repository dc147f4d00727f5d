/*
 * Batched action quantisation, hot path (C99). See action_batch.h, host/action.py
 * (actions_to_command_rows) and firmware_model/packet.py (_quantize, _quantize_one).
 *
 * Each field follows the NumPy reference operation by operation in float64:
 *   speed     = min(rint(hypot(min(|vx|, sat), min(|vy|, sat)) * 1000), speed_max)
 *   direction = rint(atan2(vy, vx) / step) mod 512, 0 where speed is 0
 *   angular   = min(rint(min(|omega|, sat) * (180 / pi)), angular_max)  (np.degrees)
 *   rotate_cw = omega < 0 and angular > 0
 *   dribble   = rint((clip(d, -1, 1) + 1) * 0.5 * dribble_max)
 *   power     = rint(clip(kick, 0, 1) * kick_power_max); mode = arm | chip? | forced if
 *               power > 0, else 0
 * with rint under the default rounding mode: half to even, as np.rint and Python's round
 * (nearbyint gives the same values but saves and restores the floating-point environment,
 * four times slower). np.minimum / np.clip are comparisons (every input is finite here);
 * -ffp-contract=off forbids fused multiply-adds. The integer results depend on hypot and
 * atan2 only through the side of a half-integer their scaled values fall on; within
 * tie_band of one the agent is marked (valid column ACT_TIE) and Python recomputes it with NumPy, as
 * _quantize_one does (NumPy's arctan2 may use SIMD kernels a last bit away from libm's
 * atan2; its hypot is libm's where measured).
 * No allocation, no global state.
 */
#include "action_batch.h"

#include <math.h>

size_t act_params_size(void) { return sizeof(act_params); }

void act_constants(int64_t out[3]) {
    out[0] = ACT_SIZE;
    out[1] = ACT_ROW;
    out[2] = ACT_TIE;
}

/* Within band of a half-integer (the test of packet._quantize_one). */
static int near_tie(double x, double band) { return fabs(x - floor(x) - 0.5) < band; }

int64_t act_rows(const act_params *p, double max_speed, double max_angular, int32_t forced,
                 int64_t n, int64_t m, const double *actions, const int64_t *ids,
                 int32_t *rows) {
    const double sat = p->saturate, band = p->tie_band;
    const double speed_max = p->speed_max, angular_max = p->angular_max;
    const int64_t steps_n = p->direction_steps;
    int64_t n_ties = 0;
    for (int64_t i = 0; i < m; ++i) {
        if (ids[i] < 0 || ids[i] > p->robot_id_max) return -1;
    }
    for (int64_t j = 0; j < n; ++j) {
        const double *a = actions + j * ACT_SIZE;
        int32_t *r = rows + j * ACT_ROW;
        for (int c = 0; c < ACT_SIZE; ++c) {
            if (!isfinite(a[c])) return -2;
        }
        const double vx = a[0] * max_speed;
        const double vy = a[1] * max_speed;
        const double omega = a[2] * max_angular;
        if (!isfinite(vx) || !isfinite(vy) || !isfinite(omega)) return -2;
        int tie = 0;
        /* speed (mm/s) */
        double ax = fabs(vx), ay = fabs(vy);
        if (ax > sat) ax = sat;
        if (ay > sat) ay = sat;
        const double speed_f = hypot(ax, ay) * 1000.0;
        double speed = speed_max;
        if (speed_f < speed_max + 1.0) {
            tie |= near_tie(speed_f, band);
            speed = rint(speed_f);
            if (speed > speed_max) speed = speed_max;
        }
        /* direction (steps of 2 pi / 512), 0 for a zero speed */
        int64_t direction = 0;
        if (speed != 0.0) {
            const double steps = atan2(vy, vx) / p->direction_step;
            tie |= near_tie(steps, band);
            direction = (int64_t)rint(steps) % steps_n;
            if (direction < 0) direction += steps_n;
        }
        /* angular speed (deg/s) and rotation sense */
        double aw = fabs(omega);
        if (aw > sat) aw = sat;
        double angular = rint(aw * p->rad_to_deg);
        if (angular > angular_max) angular = angular_max;
        /* dribbler level */
        double d = a[5];
        if (d < -1.0) d = -1.0;
        if (d > 1.0) d = 1.0;
        /* kick power and mode */
        double k = a[3];
        if (k < 0.0) k = 0.0;
        if (k > 1.0) k = 1.0;
        const double power = rint(k * p->kick_power_max);
        r[0] = tie ? ACT_TIE : 1;
        r[1] = (int32_t)speed;
        r[2] = (int32_t)direction;
        r[3] = (int32_t)rint((d + 1.0) * 0.5 * p->dribble_max);
        r[4] = omega < 0.0 && angular > 0.0;
        r[5] = (int32_t)angular;
        r[6] = (int32_t)power;
        r[7] = power > 0.0 ? (p->kick_arm | (a[4] > 0.0 ? p->kick_chip : 0) | forced) : 0;
        n_ties += tie;
    }
    return n_ties;
}
