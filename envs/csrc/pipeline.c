/*
 * The host-side pipeline of the batched core (C99). See pipeline.h, envs/vision_batch.py
 * (BatchVision's NumPy backend: observe, poll, _round) and envs/radio_queue.py (RadioQueue's
 * _send_numpy / _stage_numpy), which are ported here expression by expression.
 */
#include "pipeline.h"

#include "frame.h"

#include <math.h>

#define PL_PI 3.141592653589793
#define PL_TWO_PI (2.0 * PL_PI)

size_t pl_vision_size(void) { return sizeof(pl_vision); }

size_t pl_radio_size(void) { return sizeof(pl_radio); }

double pl_mod(double a, double b) {
    /* npy_remainder: fmod, moved to the sign of b; a zero takes the sign of b */
    double r = fmod(a, b);
    if (b == 0.0) return r;
    if (r != 0.0) {
        if ((b < 0.0) != (r < 0.0)) r += b;
    } else {
        r = copysign(0.0, b);
    }
    return r;
}

/* A selection's field index (negative: from the end), -1 when out of range. */
static inline int64_t field_of(const int64_t *fields, int32_t r, int64_t k) {
    if (!fields) return r;
    int64_t f = fields[r];
    if (f < 0) f += k;
    return (f < 0 || f >= k) ? -1 : f;
}

static int check_fields(const int64_t *fields, int32_t m, int64_t k) {
    if (!fields) return 0;
    for (int32_t r = 0; r < m; ++r)
        if (field_of(fields, r, k) < 0) return -1;
    return 0;
}

/* ------------------------------------------------------------------ vision */

int32_t pl_vision_observe(const pl_vision *s, int32_t m, const int64_t *fields,
                          const double *t, const double *ball, int64_t ball_row,
                          int32_t ball_cols, const double *pose, int64_t pose_row,
                          int64_t pose_robot) {
    const int64_t k = s->n_fields, cap = s->cap;
    const int32_t n = s->n_robots, w = 3 * (n + 1);
    if (check_fields(fields, m, k)) return -1;
    for (int32_t r = 0; r < m; ++r)
        if (s->count[field_of(fields, r, k)] >= cap) return 1;
    for (int32_t r = 0; r < m; ++r) {
        const int64_t f = field_of(fields, r, k);
        /* the ball: above the plane, projected along the camera ray onto it */
        const double *b = ball + r * ball_row;
        double bx = b[0], by = b[1];
        if (ball_cols > 2) {
            const double z = b[2];
            if (z > s->h0) {
                const double sc = s->plane_depth / (s->cam_h - z);
                bx = s->cam_x + (bx - s->cam_x) * sc;
                by = s->cam_y + (by - s->cam_y) * sc;
            }
        }
        const int64_t slot = (s->head[f] + s->count[f]) % cap;
        double *out = s->meas + (f * cap + slot) * w;
        const double *p = pose + r * pose_row;
        if (s->noisy) {
            /* truth + noise * sigma, summed as NumPy does: (noise * scale) + truth */
            const double *z = s->noise + (int64_t)r * w;
            const double *sc = s->scale + f * w;
            out[0] = z[0] * sc[0] + bx;
            out[1] = z[1] * sc[1] + by;
            out[2] = z[2] * sc[2];
            for (int32_t j = 0; j < n; ++j) {
                const double *pj = p + j * pose_robot;
                double *o = out + 3 * (j + 1);
                const double *zj = z + 3 * (j + 1), *sj = sc + 3 * (j + 1);
                o[0] = zj[0] * sj[0] + pj[0];
                o[1] = zj[1] * sj[1] + pj[1];
                o[2] = zj[2] * sj[2] + pj[2];
            }
        } else {
            out[0] = bx;
            out[1] = by;
            out[2] = 0.0;
            for (int32_t j = 0; j < n; ++j) {
                const double *pj = p + j * pose_robot;
                double *o = out + 3 * (j + 1);
                o[0] = pj[0];
                o[1] = pj[1];
                o[2] = pj[2];
            }
        }
        /* yaw to [-pi, pi) as (yaw + pi) mod 2 pi - pi; the mod changes nothing in range */
        for (int32_t j = 0; j < n; ++j) {
            double y = out[3 * (j + 1) + 2] + PL_PI;
            if (!(y >= 0.0 && y < PL_TWO_PI)) y = pl_mod(y, PL_TWO_PI);
            out[3 * (j + 1) + 2] = y - PL_PI;
        }
        /* misses: NaN values, false masks */
        uint8_t *seen = s->seen + (f * cap + slot) * (n + 1);
        int ball_seen = 1;
        if (s->ball_miss) ball_seen = s->u_ball[r] >= s->p_ball;
        seen[0] = (uint8_t)ball_seen;
        if (s->robot_miss) {
            const double *u = s->u_robot + (int64_t)r * n;
            if (!ball_seen) out[0] = out[1] = out[2] = NAN;
            for (int32_t j = 0; j < n; ++j) {
                const int ok = u[j] >= s->p_robot;
                seen[j + 1] = (uint8_t)ok;
                if (!ok) out[3 * (j + 1)] = out[3 * (j + 1) + 1] = out[3 * (j + 1) + 2] = NAN;
            }
        } else {
            if (!ball_seen) out[0] = out[1] = NAN;
            for (int32_t j = 0; j < n; ++j) seen[j + 1] = 1;
        }
        double *tm = s->times + (f * cap + slot) * 3;
        const double tc = t[r];
        tm[0] = tc;
        tm[1] = tc + s->sent_delay[f];
        tm[2] = tc + s->delay[f];
        s->fnum[f * cap + slot] = s->frame_number[f];
        s->frame_number[f] += 1;
        s->count[f] += 1;
        s->last_capture[f] = tc;
    }
    return 0;
}

/* Frames of field f that arrived by limit, counted from its head. */
static inline int64_t arrived_frames(const pl_vision *s, int64_t f, double limit) {
    const int64_t cap = s->cap, c = s->count[f], h = s->head[f];
    int64_t j = 0;
    while (j < c && s->times[(f * cap + (h + j) % cap) * 3 + 2] <= limit) ++j;
    return j;
}

int32_t pl_vision_poll(const pl_vision *s, int32_t m, const int64_t *fields,
                       const double *t_now, int64_t t_stride) {
    const int64_t k = s->n_fields, cap = s->cap;
    const int32_t n = s->n_robots, w = 3 * (n + 1);
    if (check_fields(fields, m, k)) return INT32_MIN;
    int64_t rounds = 0;
    for (int32_t r = 0; r < m; ++r) {
        const int64_t got = arrived_frames(s, field_of(fields, r, k), t_now[r * t_stride] + s->time_eps);
        if (got > rounds) rounds = got;
    }
    if (rounds > s->rounds) return (int32_t)-rounds;
    for (int32_t r = 0; r < m; ++r) {
        const int64_t f = field_of(fields, r, k);
        const int64_t got = arrived_frames(s, f, t_now[r * t_stride] + s->time_eps);
        const int64_t h = s->head[f];
        for (int64_t j = 0; j < rounds; ++j) {
            const int64_t o = j * k + r;
            double *ot = s->o_times + o * 3;
            double *om = s->o_meas + o * w;
            uint8_t *os = s->o_seen + o * (n + 1);
            if (j < got) {
                const int64_t slot = f * cap + (h + j) % cap;
                const double *it = s->times + slot * 3;
                const double *im = s->meas + slot * w;
                const uint8_t *is = s->seen + slot * (n + 1);
                ot[0] = it[0];
                ot[1] = it[1];
                ot[2] = it[2];
                for (int32_t c = 0; c < w; ++c) om[c] = im[c];
                for (int32_t c = 0; c <= n; ++c) os[c] = is[c];
                s->o_fnum[o] = s->fnum[slot];
                s->o_present[o] = 1;
            } else {
                ot[0] = ot[1] = ot[2] = NAN;
                for (int32_t c = 0; c < w; ++c) om[c] = NAN;
                for (int32_t c = 0; c <= n; ++c) os[c] = 0;
                s->o_fnum[o] = -1;
                s->o_present[o] = 0;
            }
        }
        if (got) {
            s->count[f] -= got;
            s->head[f] = (h + got) % cap;
        }
    }
    return (int32_t)rounds;
}

/* ------------------------------------------------------------------ radio queue */

int32_t pl_radio_send(const pl_radio *s, int32_t m, const int64_t *fields,
                      const double *t_arr, const int32_t *rows, int64_t send_no,
                      int32_t *slot_out) {
    const int64_t k = s->n_fields;
    const int32_t nt = s->n_teams;
    if (check_fields(fields, m, k)) return -1;
    /* a ring without a free slot for a frame that is not lost: grow first */
    int32_t full = 0;
    for (int32_t j = 0; j < nt; ++j) {
        const int32_t team = s->teams[j], q = s->q[team];
        for (int32_t r = 0; r < m; ++r) {
            if (isinf(t_arr[r * nt + j])) continue;
            const double *a = s->arrival[team] + field_of(fields, r, k) * q;
            int32_t free_slot = 0;
            for (int32_t i = 0; i < q && !free_slot; ++i) free_slot = isinf(a[i]) != 0;
            if (!free_slot) {
                full |= 1 << team;
                break;
            }
        }
    }
    if (full) return full;
    for (int32_t j = 0; j < nt; ++j) {
        const int32_t team = s->teams[j], q = s->q[team], nr = s->n_rows[team];
        const int32_t *team_rows = s->rows[team];
        for (int32_t r = 0; r < m; ++r) {
            const int64_t f = field_of(fields, r, k);
            int64_t *seq = s->sequence + f * 2 + team;
            const int32_t frame_seq = (int32_t)*seq;
            *seq = (*seq + 1) & 0xFFFF;
            const double ta = t_arr[r * nt + j];
            if (isinf(ta)) {
                slot_out[r * nt + j] = -1;
                continue;
            }
            double *a = s->arrival[team] + f * q;
            int32_t slot = 0;
            while (!isinf(a[slot])) ++slot;
            a[slot] = ta;
            s->order[team][f * q + slot] = send_no;
            s->bad[team][f * q + slot] = 0;
            s->seq[team][f * q + slot] = frame_seq;
            int32_t *pay = s->payload[team] + (f * q + slot) * nr * PL_CMD_FIELDS;
            const int32_t *src = rows + (int64_t)r * s->n_robots * PL_CMD_FIELDS;
            for (int32_t i = 0; i < nr; ++i)
                for (int32_t c = 0; c < PL_CMD_FIELDS; ++c)
                    pay[i * PL_CMD_FIELDS + c] = src[team_rows[i] * PL_CMD_FIELDS + c];
            slot_out[r * nt + j] = slot;
        }
    }
    return 0;
}

int32_t pl_radio_stage(const pl_radio *s, int32_t m, const int64_t *fields, const double *t,
                       int32_t *deliver, uint8_t *post, double *t_del, int32_t *rare) {
    const int64_t k = s->n_fields;
    const int32_t nt = s->n_teams, width = s->n_robots * PL_CMD_FIELDS;
    if (check_fields(fields, m, k)) return -1;
    int32_t n_rare = 0;
    for (int32_t r = 0; r < m; ++r) {
        const int64_t f = field_of(fields, r, k);
        const double t0 = t[f];
        /* the delivery step: the first physics step whose start the next arrival reached */
        double t_next = INFINITY;
        for (int32_t j = 0; j < nt; ++j) {
            const int32_t team = s->teams[j], q = s->q[team];
            const double *a = s->arrival[team] + f * q;
            for (int32_t i = 0; i < q; ++i)
                if (a[i] < t_next) t_next = a[i];
        }
        int32_t step = -1;
        double td = t0 + s->steps_dt;
        for (int32_t i = 0; i < s->steps; ++i) {
            const double tk = t0 + s->kdt[i];
            if (t_next <= tk) {
                step = i;
                td = tk;
                break;
            }
        }
        deliver[r] = step;
        post[r] = step < 0;
        t_del[r] = td;
        const int32_t n = s->n_robots;
        int32_t *cmd = s->commands + f * width;
        int32_t *staged_seq = s->staged_seq + f * n;
        for (int32_t c = 0; c < width; ++c) cmd[c] = 0;
        for (int32_t i = 0; i < n; ++i) staged_seq[i] = -1;
        for (int32_t j = 0; j < nt; ++j) {
            const int32_t team = s->teams[j], q = s->q[team], nr = s->n_rows[team];
            double *a = s->arrival[team] + f * q;
            const int64_t *order = s->order[team] + f * q;
            const uint8_t *bad = s->bad[team] + f * q;
            int32_t got = 0, corrupted = 0, best = -1;
            for (int32_t i = 0; i < q; ++i) {
                if (!(a[i] <= td)) continue;
                ++got;
                corrupted |= bad[i];
                /* the newest frame: the last sent */
                if (best < 0 || order[i] > order[best]) best = i;
            }
            if (!got) continue;
            if (corrupted) {
                rare[2 * n_rare] = r;
                rare[2 * n_rare + 1] = team;
                ++n_rare;
                continue;
            }
            const int32_t *pay = s->payload[team] + (f * q + best) * nr * PL_CMD_FIELDS;
            const int32_t *team_rows = s->rows[team];
            const int32_t frame_seq = s->seq[team][f * q + best];
            for (int32_t i = 0; i < nr; ++i) {
                for (int32_t c = 0; c < PL_CMD_FIELDS; ++c)
                    cmd[team_rows[i] * PL_CMD_FIELDS + c] = pay[i * PL_CMD_FIELDS + c];
                staged_seq[team_rows[i]] = frame_seq;
            }
            s->accepted[f * 2 + team] += got;
            for (int32_t i = 0; i < q; ++i)
                if (a[i] <= td) a[i] = INFINITY;
        }
        /* the firmware's communication module: a frame older than the one in force */
        fw_stage(n, 1, cmd, staged_seq, cmd, s->last_sequence + f * n, s->missed + f * n,
                 s->watchdog_frames, s->stale + f * n);
    }
    return n_rare;
}

/* ------------------------------------------------------------------ one frame */

size_t pl_core_size(void) { return sizeof(pl_core); }

/* Core.true_state's arrays: robots (x, y, yaw, vx, vy, omega) from the first 3 n of qpos
 * and qvel, the yaw wrapped as NumPy's mod(yaw + pi, 2 pi) - pi; the ball's free joint. */
static void write_truth(const pl_core *c) {
    const int32_t n = c->n_robots;
    for (int32_t i = 0; i < c->n_fields; ++i) {
        const double *q = c->qpos + (int64_t)i * c->nq, *v = c->qvel + (int64_t)i * c->nv;
        double *o = c->true_robots + (int64_t)i * n * 6;
        for (int32_t j = 0; j < n; ++j, o += 6) {
            o[0] = q[3 * j];
            o[1] = q[3 * j + 1];
            o[2] = pl_mod(q[3 * j + 2] + PL_PI, PL_TWO_PI) - PL_PI;
            o[3] = v[3 * j];
            o[4] = v[3 * j + 1];
            o[5] = v[3 * j + 2];
        }
        double *b = c->true_ball + (int64_t)i * 6;
        for (int32_t j = 0; j < 3; ++j) {
            b[j] = q[c->ball_q + j];
            b[3 + j] = v[c->ball_v + j];
        }
    }
}

int32_t pl_core_step(const pl_core *c) {
    const pl_vision *vs = c->vision;
    const int32_t k = c->n_fields;
    for (int32_t i = 0; i < k; ++i)
        if (vs->count[i] >= vs->cap) return 4;
    if (c->track && c->n_track_frames < vs->rounds) return -3;
    const int32_t rc = pl_radio_send(c->radio, k, NULL, c->t_arr, c->rows, c->send_no,
                                     c->slot_out);
    if (rc) return rc; /* a full ring (nothing done) or -1 */
    if (pl_radio_stage(c->radio, k, NULL, c->t, c->deliver, c->post, c->t_del, c->rare))
        return -2;
    sim_frame_batch((const sim_context *const *)c->ctx, k, c->deliver, c->post, c->n_kicks,
                    c->qpos, c->qvel);
    if (c->true_robots) write_truth(c);
    int32_t kicks = 0;
    for (int32_t i = 0; i < k; ++i) {
        kicks += c->n_kicks[i];
        c->kicked[i] = c->n_kicks[i] > 0;
        c->t0[i] = c->t[i];
        c->t[i] = c->t[i] + c->frame_time;
    }
    const double *ball = c->qpos + c->ball_q;
    if (pl_vision_observe(vs, k, NULL, c->t, ball, c->nq, 3, c->qpos, c->nq, 3)) return -1;
    const int32_t rounds = pl_vision_poll(vs, k, NULL, c->t, 1);
    if (rounds < 0) return -1;
    if (c->track) {
        for (int32_t j = 0; j < rounds; ++j) c->track(c->tracker, c->track_frames[j]);
        if (c->world) c->world(c->tracker, c->world_query);
    }
    for (int32_t i = 0; i < k; ++i) c->frame[i] += 1;
    c->out[0] = kicks;
    c->out[1] = rounds;
    return 0;
}
