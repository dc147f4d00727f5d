/*
 * Batched egocentric observations, hot path (C99). See observation_batch.h and
 * host/observation.py (_fixed_blocks, build_observations and the NumPy reference of
 * build_observations_batch).
 *
 * Every floating-point expression is written in the same order as its Python twin and
 * compiled without contraction (-ffp-contract=off), so that the result equals the NumPy
 * reference bit for bit wherever NumPy's cos, sin and hypot are libm's (the scalar builder
 * already assumes so: its fixed blocks use math.cos / math.sin, its relative blocks np.cos /
 * np.sin, its distances np.hypot) and where the compiler's merging of cos(x) and sin(x)
 * into one sincos call keeps their bits (glibc's does). tests/host/test_observation_batch.py
 * checks the bits over many random worlds. No allocation, no global state.
 */
#include "observation_batch.h"

#include <math.h>

size_t obs_layout_size(void) { return sizeof(obs_layout); }

void obs_constants(int64_t out[5]) {
    out[0] = OBS_ROBOT_COLUMNS;
    out[1] = OBS_BALL_COLUMNS;
    out[2] = OBS_FIXED;
    out[3] = OBS_OTHER;
    out[4] = OBS_ACTION;
}

void obs_batch(const obs_layout *layout, int64_t n_fields, const double *robots,
               const uint8_t *robot_visible, const double *ball, const uint8_t *ball_visible,
               const double *targets, const double *priors, float *out) {
    const int64_t k = layout->k, n = layout->n, n_other = layout->n_other;
    const int64_t size = layout->size;
    const double hl = layout->half_length, hw = layout->half_width;
    const double pos = layout->pos_scale, vel = layout->vel_scale;
    const double omega_scale = layout->omega_scale, height = layout->height_scale;
    for (int64_t f = 0; f < n_fields; ++f) {
        const double *field = robots + f * n * OBS_ROBOT_COLUMNS;
        const uint8_t *vis = robot_visible + f * n;
        const double *b = ball + f * OBS_BALL_COLUMNS;
        const double ball_vis = ball_visible[f] ? 1.0 : 0.0;
        for (int64_t a = 0; a < k; ++a) {
            const double *me = field + layout->agents[a] * OBS_ROBOT_COLUMNS;
            const double x = me[0], y = me[1], yaw = me[2], vx = me[3], vy = me[4];
            const double omega = me[5];
            const double sign = layout->sign[a];
            float *o = out + (f * k + a) * size;
            const double c = cos(yaw);
            const double s = sin(yaw);
            double dx, dy;
            /* ball */
            dx = b[0] - x;
            dy = b[1] - y;
            const double bdx = c * dx + s * dy;
            const double bdy = -s * dx + c * dy;
            /* target (default: the attacked goal's centre, 0.0 - y as in the reference) */
            if (targets == NULL) {
                dx = sign * hl - x;
                dy = 0.0 - y;
            } else {
                const double *t = targets + (f * k + a) * 2;
                dx = t[0] - x;
                dy = t[1] - y;
            }
            const double tdx = c * dx + s * dy;
            const double tdy = -s * dx + c * dy;
            /* opponent goal */
            dx = sign * hl - x;
            dy = -y;
            const double ox = c * dx + s * dy;
            const double oy = -s * dx + c * dy;
            /* own goal */
            dx = -sign * hl - x;
            const double wx = c * dx + s * dy;
            const double wy = -s * dx + c * dy;

            o[0] = (float)(sign * x / hl);
            o[1] = (float)(sign * y / hw);
            o[2] = (float)(sign * c);
            o[3] = (float)(sign * s);
            o[4] = (float)((c * vx + s * vy) / vel);
            o[5] = (float)((-s * vx + c * vy) / vel);
            o[6] = (float)(omega / omega_scale);
            o[7] = (float)(bdx / pos);
            o[8] = (float)(bdy / pos);
            o[9] = (float)(hypot(bdx, bdy) / pos);
            o[10] = (float)((c * b[3] + s * b[4]) / vel);
            o[11] = (float)((-s * b[3] + c * b[4]) / vel);
            o[12] = (float)(b[2] / height);
            o[13] = (float)ball_vis;
            o[14] = (float)(tdx / pos);
            o[15] = (float)(tdy / pos);
            o[16] = (float)(hypot(tdx, tdy) / pos);
            o[17] = (float)(ox / pos);
            o[18] = (float)(oy / pos);
            o[19] = (float)(wx / pos);
            o[20] = (float)(wy / pos);

            /* teammates and opponents: zeros for an empty slot; an invisible robot's entries
             * are multiplied by 0.0 (so a negative entry gives -0.0, as in the reference) */
            float *r = o + OBS_FIXED;
            const int64_t *slots = layout->slots + a * n_other;
            for (int64_t i = 0; i < n_other; ++i, r += OBS_OTHER) {
                const int64_t j = slots[i];
                if (j < 0) {
                    for (int e = 0; e < OBS_OTHER; ++e) r[e] = 0.0f;
                    continue;
                }
                const double *q = field + j * OBS_ROBOT_COLUMNS;
                const double v = vis[j] ? 1.0 : 0.0;
                const double px = q[0] - x, pvx = q[3] - vx;
                const double py = q[1] - y, pvy = q[4] - vy;
                const double dyaw = q[2] - yaw;
                r[0] = (float)((c * px + s * py) / pos * v);
                r[1] = (float)((-s * px + c * py) / pos * v);
                r[2] = (float)((c * pvx + s * pvy) / vel * v);
                r[3] = (float)((-s * pvx + c * pvy) / vel * v);
                r[4] = (float)(cos(dyaw) * v);
                r[5] = (float)(sin(dyaw) * v);
                r[6] = (float)(1.0 * v);
            }
            if (layout->prior) {
                const double *p = priors + (f * k + a) * OBS_ACTION;
                float *d = o + OBS_FIXED + n_other * OBS_OTHER;
                for (int e = 0; e < OBS_ACTION; ++e) d[e] = (float)p[e];
            }
        }
    }
}
