/* The C hot path of host.tracker_batch.BatchTracker (see tracker_batch.c).
 *
 * The state lives in NumPy arrays owned by the Python object; tb_tracker holds their
 * addresses (set once at construction) and the filter constants. host/_native.py mirrors
 * these structs with ctypes and checks their sizes against tb_*_size().
 */
#ifndef TRACKER_BATCH_H
#define TRACKER_BATCH_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    int64_t n_fields; /* K */
    int64_t n_robots; /* n */
    int64_t n_cameras; /* camera clocks per field */
    /* Robots: index 0 position (x and y alike), 1 yaw. */
    double robot_r[2];             /* measurement variance */
    double robot_q[2];             /* white-noise acceleration spectral density */
    double robot_init_rate_var[2]; /* rate variance of a new track */
    double robot_init_yaw_var_no_yaw; /* yaw variance of a new track without yaw (pi^2) */
    double robot_timeout;
    double robot_reset2; /* reset distance squared */
    double robot_max_ext;
    /* Ball. */
    double ball_r;
    double ball_q;
    double ball_decel;
    double ball_init_var;
    double ball_timeout;
    double ball_gate;
    double ball_window;
    double ball_max_speed;
    double ball_max_ext;
    /* Entry checks. */
    double max_pos;  /* |x|, |y| above this is implausible */
    double max_jump; /* a capture time this far from the field's latest is a clock jump */
    /* State: robots (12, K, n) rows x y yaw vx vy omega A A_yaw B B_yaw C C_yaw,
       their state time (K, n) and seen flag (K, n). */
    double *robot;
    double *robot_t;
    uint8_t *robot_seen;
    /* Ball, one (K,) array each. */
    double *bx, *by, *bvx, *bvy, *ba, *bb, *bc, *bt, *btm;
    double *pend_x, *pend_y, *pend_t;
    uint8_t *bseen, *pend_valid;
    double *camera_t;      /* (K, n_cameras) latest accepted capture time, NaN: none */
    double *t_last;        /* (K,) latest accepted capture time of any camera */
    double *jump_t;        /* (K,) capture time of a pending clock jump, NaN: none */
    int64_t *frames, *stale_frames, *robot_resets, *ball_outliers, *ball_resets;
    int64_t *stale_measurements, *bad_times, *bad_positions, *bad_orientations;
    int64_t *clock_outliers, *clock_jumps;
} tb_tracker;

/* One update call: m selected fields (fields: the address of m int64 field indices, or
   0 for all K in order), then each input's address and byte strides. */
typedef struct {
    int64_t m, fields;
    int64_t t, t_s;
    int64_t camera, camera_s; /* int64 camera index per field; address 0: camera 0 */
    int64_t present, present_s;
    int64_t ball_xy, ball_xy_s0, ball_xy_s1;
    int64_t ball_seen, ball_seen_s;
    int64_t robot_xy, robot_xy_s0, robot_xy_s1, robot_xy_s2;
    int64_t robot_yaw, robot_yaw_s0, robot_yaw_s1;
    int64_t robot_seen, robot_seen_s0, robot_seen_s1;
} tb_frame;

/* One world query: t_now (address and byte stride) and the outputs, C-contiguous:
   ball (m, 6) float64, ball_visible (m,) bool, robots (m, n, 6) float64,
   robot_visible (m, n) bool. */
typedef struct {
    int64_t m, fields;
    int64_t t_now, t_now_s;
    int64_t ball, ball_visible, robots, robot_visible;
} tb_query;

size_t tb_tracker_size(void);
size_t tb_frame_size(void);
size_t tb_query_size(void);
void tb_update(const tb_tracker *s, const tb_frame *f);
void tb_world(const tb_tracker *s, const tb_query *q);
/* math.hypot(x, y) as CPython computes it (for tests). */
double tb_py_hypot(double x, double y);

#endif
