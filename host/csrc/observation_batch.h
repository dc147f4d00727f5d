/*
 * Batched egocentric observations, hot path (C99).
 *
 * Mirrors the NumPy reference of host.observation.build_observations_batch (and so the
 * scalar build_observations): the same float64 operations in the same order, entry by entry,
 * then one cast to float32. The layout struct is mirrored by ctypes in host/_native.py;
 * obs_layout_size() and obs_constants() let Python check it at load time.
 *
 * Arrays are C-contiguous: robots (K, n, 6), robot_visible (K, n) bytes (0 or 1), ball
 * (K, 6), ball_visible (K,) bytes, targets (K, k, 2), priors (K, k, 6), out (K, k, size).
 */
#ifndef HOST_OBSERVATION_BATCH_H
#define HOST_OBSERVATION_BATCH_H

#include <stddef.h>
#include <stdint.h>

#define OBS_ROBOT_COLUMNS 6 /* x, y, yaw, vx, vy, omega */
#define OBS_BALL_COLUMNS 6  /* x, y, z, vx, vy, vz */
#define OBS_FIXED 21        /* self 7, ball 7, target 3, opponent goal 2, own goal 2 */
#define OBS_OTHER 7         /* dx, dy, dvx, dvy, cos, sin of the relative heading, visible */
#define OBS_ACTION 6        /* the prior block */

/* What one (team column, agents, spec) fixes; built once and cached by the caller. */
typedef struct {
    int64_t k;            /* observing agents */
    int64_t n;            /* robots per field */
    int64_t n_other;      /* teammate + opponent slots per agent */
    int64_t size;         /* observation length */
    int64_t prior;        /* 1 if the prior block is present (priors must then be given) */
    double half_length;   /* spec.half_length_m */
    double half_width;    /* spec.half_width_m */
    double pos_scale;     /* POS_SCALE_M */
    double vel_scale;     /* VEL_SCALE_M_S */
    double omega_scale;   /* OMEGA_SCALE_RAD_S */
    double height_scale;  /* HEIGHT_SCALE_M */
    const int64_t *agents; /* (k) world rows of the observers, in [0, n) */
    const double *sign;    /* (k) +1 blue, -1 yellow */
    const int64_t *slots;  /* (k, n_other) world rows of the slots, -1 for an empty slot */
} obs_layout;

size_t obs_layout_size(void);

/* OBS_ROBOT_COLUMNS, OBS_BALL_COLUMNS, OBS_FIXED, OBS_OTHER, OBS_ACTION, in this order. */
void obs_constants(int64_t out[5]);

/* Fill out (n_fields, k, size); targets may be NULL (the attacked goal's centre), priors is
 * read only when layout->prior. */
void obs_batch(const obs_layout *layout, int64_t n_fields, const double *robots,
               const uint8_t *robot_visible, const double *ball, const uint8_t *ball_visible,
               const double *targets, const double *priors, float *out);

#endif
