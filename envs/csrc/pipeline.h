/*
 * The host-side pipeline of the core in C (C99): the vision capture and poll of
 * envs.vision_batch.BatchVision, the radio queue of envs.radio_queue.RadioQueue (send /
 * stage) and one whole frame of every field of envs.core.Core (pl_core_step). Compiled
 * into the frame library (envs/_frame_native.py), mirrored there by ctypes; pl_*_size()
 * let Python check the layout at load time.
 *
 * Mirrors the NumPy reference implementations (BatchVision(backend="numpy"),
 * Core(backend="python")) operation by operation, compiled without contraction
 * (-ffp-contract=off), so that both give the same bits. The random numbers are NumPy's:
 * Python draws them into the buffers named below before each call.
 *
 * No allocation, no global state. Every array is C-contiguous unless a stride is passed;
 * strides are in elements. Field selections ("fields", NULL: all fields, row r is field r)
 * are int64 indices; negative ones count from the end as in NumPy.
 */
#ifndef ENVS_PIPELINE_H
#define ENVS_PIPELINE_H

#include <stddef.h>
#include <stdint.h>

#define PL_MAX_ROBOTS 12
#define PL_CMD_FIELDS 8

/* ------------------------------------------------------------------ vision */

/* BatchVision's state: K fields of n robots, a ring of cap frames per field. */
typedef struct {
    int32_t n_fields;
    int32_t n_robots;
    int32_t cap;                /* ring slots per field */
    int32_t rounds;             /* round buffers of the poll output (>= cap) */
    int32_t noisy;              /* some sigma is not zero: noise is drawn */
    int32_t ball_miss;          /* ball_miss_probability > 0: ball uniforms are drawn */
    int32_t robot_miss;         /* robot_miss_probability > 0 and n > 0: robot uniforms */
    int32_t pad_;
    double cam_x, cam_y;        /* camera position over the field */
    double h0;                  /* ball plane height */
    double cam_h;               /* camera height */
    double plane_depth;         /* cam_h - h0 */
    double p_ball, p_robot;     /* miss probabilities */
    double time_eps;            /* poll's tolerance on arrival times */
    const double *scale;        /* (K, n+1, 3) noise scale, laid out as the noise draw */
    const double *delay;        /* (K,) capture to arrival */
    const double *sent_delay;   /* (K,) capture to leaving the processor */
    int64_t *head;              /* (K,) ring slot of the oldest frame in flight */
    int64_t *count;             /* (K,) frames in flight */
    int64_t *frame_number;      /* (K,) the next frame's number */
    double *last_capture;       /* (K,) */
    double *times;              /* (K, cap, 3) t_capture, t_sent, t_received */
    int64_t *fnum;              /* (K, cap) */
    double *meas;               /* (K, cap, n+1, 3) row 0 ball (x, y, -), rows 1..n robots */
    uint8_t *seen;              /* (K, cap, n+1) */
    const double *noise;        /* (K, n+1, 3) the standard normals, rows 0..m-1 used */
    const double *u_ball;       /* (K,) the ball miss uniforms */
    const double *u_robot;      /* (K, n) the robot miss uniforms */
    /* poll output: round j, row r at index j * K + r */
    double *o_times;            /* (rounds, K, 3) */
    double *o_meas;             /* (rounds, K, n+1, 3) */
    uint8_t *o_seen;            /* (rounds, K, n+1) */
    int64_t *o_fnum;            /* (rounds, K) */
    uint8_t *o_present;         /* (rounds, K) */
} pl_vision;

size_t pl_vision_size(void);

/* NumPy's float remainder (np.mod): the sign of b, +-0 as copysign(0, b). */
double pl_mod(double a, double b);

/*
 * BatchVision.observe: one frame per selected field into its ring. Row r of the inputs is
 * t[r], the ball ball[r * ball_row + c] (c < ball_cols; ball_cols >= 2, a third column is
 * the height) and robot j's pose pose[r * pose_row + j * pose_robot + c] (c < 3).
 * Returns 0; 1 when some selected field's ring is full (nothing done: grow and call
 * again); -1 for a field index out of range (nothing done).
 */
int32_t pl_vision_observe(const pl_vision *s, int32_t m, const int64_t *fields,
                          const double *t, const double *ball, int64_t ball_row,
                          int32_t ball_cols, const double *pose, int64_t pose_row,
                          int64_t pose_robot);

/*
 * BatchVision.poll: the frames of the selected fields that arrived by t_now[r * t_stride]
 * (+ time_eps), oldest first, into rounds 0..R-1 of the output (absent rows blanked: NaN,
 * false, frame -1) and out of flight. Returns R; -R when R exceeds s->rounds (nothing
 * done); INT32_MIN for a field index out of range (nothing done).
 */
int32_t pl_vision_poll(const pl_vision *s, int32_t m, const int64_t *fields,
                       const double *t_now, int64_t t_stride);

/* ------------------------------------------------------------------ radio queue */

/* RadioQueue's frames in flight: per team code (0 blue, 1 yellow) a ring of q slots per
 * field. */
typedef struct {
    int32_t n_fields;
    int32_t n_robots;
    int32_t n_teams;                        /* teams with robots */
    int32_t steps;                          /* physics steps per frame */
    int32_t watchdog_frames;                /* the firmware's (fw_stage) */
    int32_t pad_;
    int32_t teams[2];                       /* their codes, in order */
    int32_t q[2];                           /* slots per field, per team code */
    int32_t n_rows[2];                      /* robots per team code */
    int32_t rows[2][PL_MAX_ROBOTS];         /* their robot rows */
    double steps_dt;                        /* steps * dt */
    const double *kdt;                      /* (steps,) k * dt */
    double *arrival[2];                     /* (K, q) arrival time, inf: free slot */
    int64_t *order[2];                      /* (K, q) send counter */
    int32_t *payload[2];                    /* (K, q, n_rows, 8) command rows */
    uint8_t *bad[2];                        /* (K, q) corrupted: decoded by Python */
    int32_t *seq[2];                        /* (K, q) the frame's sequence number */
    int64_t *sequence;                      /* (K, 2) next packet sequence per team code */
    int64_t *accepted;                      /* (K, 2) clean frames accepted */
    int32_t *commands;                      /* (K, n, 8) the firmware's command rows */
    int32_t *staged_seq;                    /* (K, n) scratch: the staged rows' sequences */
    /* the firmware's communication state (bound by every field's Firmware), fw_stage's */
    int32_t *last_sequence;                 /* (K, n) sequence in force, -1: none */
    const int32_t *missed;                  /* (K, n) consecutive missed frames */
    int64_t *stale;                         /* (K, n) stale frames ignored */
} pl_radio;

size_t pl_radio_size(void);

/*
 * RadioQueue.send after BatchRadio.transmit: the frame of each selected field and team j
 * (t_arr[r * n_teams + j] its arrival, inf: lost) into the first free slot of its ring
 * with order send_no, payload rows[r, team rows], seq the team's sequence and bad = 0;
 * slot_out[r * n_teams + j] the slot (-1: lost); every selected field's sequence of every
 * team advanced (mod 2^16).
 * Returns 0; a mask of 1 << team code when some ring of that team is full (nothing done:
 * grow and call again); -1 for a field index out of range (nothing done).
 */
int32_t pl_radio_send(const pl_radio *s, int32_t m, const int64_t *fields,
                      const double *t_arr, const int32_t *rows, int64_t send_no,
                      int32_t *slot_out);

/*
 * RadioQueue.stage: per selected field (time t[field]), the delivery step (deliver[r], -1:
 * after the frame; post[r] = deliver[r] < 0) and delivery time t_del[r]; its command rows
 * zeroed, then per team the clean arrival sent last (the newest order) staged with its
 * sequence, arrivals counted in accepted and their slots freed; then the firmware's
 * sequence check (fw_stage, in place) on the field's rows: a frame not newer than the
 * command in force is zeroed (a missed frame) and counted in stale. A team whose arrivals
 * include a corrupted frame is left to Python: its rows zero, its slots untouched, (r, team
 * code) appended to rare.
 * Returns the number of pairs in rare (room for 2 m); -1 for a field index out of range
 * (nothing done).
 */
int32_t pl_radio_stage(const pl_radio *s, int32_t m, const int64_t *fields, const double *t,
                       int32_t *deliver, uint8_t *post, double *t_del, int32_t *rare);

/* ------------------------------------------------------------------ one frame */

/* A C call of another library that pl_core_step makes for its caller: fn(state, args)
 * (the host's tracker: tb_update / tb_world of host/csrc/tracker_batch.c). */
typedef void (*pl_hook)(const void *state, const void *args);

/* Everything pl_core_step needs for a frame of every field (envs.core.Core's fast path);
 * the pointers stay valid between frames (Python rebinds what grows). */
typedef struct {
    const pl_radio *radio;
    const pl_vision *vision;
    const void *const *ctx;                 /* (K,) sim_context pointers (frame.h) */
    int32_t n_fields;
    int32_t nq, nv;                         /* qpos / qvel width of every field */
    int32_t ball_q;                         /* first qpos address of the ball */
    double frame_time;                      /* steps * dt */
    int64_t send_no;                        /* this frame's send counter */
    const double *t_arr;                    /* (K * n_teams,) radio arrivals, inf: lost */
    const int32_t *rows;                    /* (K, n, 8) this frame's command rows */
    double *t;                              /* (K,) field times: read, then advanced */
    double *t0;                             /* (K,) out: the times before the frame */
    int32_t *slot_out;                      /* (K, n_teams) send scratch */
    int32_t *deliver;                       /* (K,) stage scratch */
    uint8_t *post;                          /* (K,) */
    double *t_del;                          /* (K,) */
    int32_t *rare;                          /* (2K, 2) */
    int32_t *n_kicks;                       /* (K,) out: kicks per field */
    uint8_t *kicked;                        /* (K,) out: n_kicks > 0 */
    double *qpos, *qvel;                    /* (K, nq), (K, nv) out */
    int32_t *out;                           /* (2,) out: total kicks, vision rounds */
    /* the ground truth after the frame (Core.true_state), not written when NULL */
    int32_t n_robots;                       /* robots per field: qpos / qvel 3 n first */
    int32_t ball_v;                         /* first qvel address of the ball */
    double *true_robots;                    /* (K, n, 6) x y yaw (wrapped) vx vy omega */
    double *true_ball;                      /* (K, 6) x y z vx vy vz */
    /* the host's tracker, fed with the poll's rounds (not called when track is NULL) */
    pl_hook track;                          /* track(tracker, track_frames[j]) per round j */
    pl_hook world;                          /* then world(tracker, world_query) if set */
    const void *tracker;
    const void *const *track_frames;        /* (n_track_frames,) one per round buffer */
    int32_t n_track_frames;                 /* >= the vision's rounds */
    int32_t pad_;
    const void *world_query;
    int64_t *frame;                         /* (K,) frames since reset: += 1 */
} pl_core;

size_t pl_core_size(void);

/*
 * One frame of every field: pl_radio_send (t_arr, rows, send_no), pl_radio_stage at t
 * (the firmware's sequence check included),
 * sim_frame_batch, the truth (true_robots, true_ball: the yaw wrapped as NumPy's
 * mod(yaw + pi, 2 pi) - pi), t0 = t and t += frame_time, pl_vision_observe of every
 * field's ball and robots at the new t (the draws in the vision's buffers),
 * pl_vision_poll at t, then track(tracker, track_frames[j]) for every round j polled and
 * world(tracker, world_query); frame += 1.
 * Returns 0 (out[0] kicks, out[1] rounds polled); before doing anything, 4 when a vision
 * ring is full, else pl_radio_send's mask of full radio rings (grow and call again), or -3
 * when the tracker has fewer frame blocks than the vision has round buffers; -2 when a
 * corrupted frame arrived (the caller's queue must not hold any: frames are corrupted only
 * with bit errors, which take the step-by-step path).
 */
int32_t pl_core_step(const pl_core *c);

#endif /* ENVS_PIPELINE_H */
