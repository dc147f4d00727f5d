/* The C hot path of host.tracker_batch.BatchTracker: the same Kalman filters, field by
 * field and robot by robot, in the NumPy backend's float64 order term by term.
 *
 * Only + - * / and sqrt are used beside fmod, frexp and ldexp (all exact) and CPython's
 * hypot algorithm written out (py_hypot), so the results equal the NumPy backend's bit for
 * bit on every platform. Compile with -ffp-contract=off: a fused
 * multiply-add would change the last bit.
 *
 * Only entries that are measured are computed; the NumPy backend computes every entry
 * and keeps the measured ones, which gives the same numbers.
 */
#include "tracker_batch.h"

#include <math.h>
#include <string.h>

#define PI 3.141592653589793
#define TWO_PI 6.283185307179586

size_t tb_tracker_size(void) { return sizeof(tb_tracker); }
size_t tb_frame_size(void) { return sizeof(tb_frame); }
size_t tb_query_size(void) { return sizeof(tb_query); }

/* np.minimum: NaN if either is NaN. */
static double np_minimum(double a, double b) { return (a <= b || isnan(a)) ? a : b; }

/* np.fmin: the other one where one is NaN. */
static double np_fmin(double a, double b) { return (a <= b || isnan(b)) ? a : b; }

/* fmod(x, 2pi), bit for bit, without the libm call where |x| < 4pi (almost always): by
   Sterbenz's lemma x -/+ 2pi is exact there, as fmod's result is. */
static inline double fmod_two_pi(double x) {
    if (x >= 0.0) { /* -0.0 too: fmod keeps it */
        if (x < TWO_PI) return x;
        if (x < 2.0 * TWO_PI) return x - TWO_PI;
    } else if (x > -TWO_PI) {
        return x;
    } else if (x > -2.0 * TWO_PI) {
        double r = x + TWO_PI;
        return r == 0.0 ? -0.0 : r; /* fmod(-2pi, 2pi) is -0.0 */
    }
    return fmod(x, TWO_PI); /* also NaN and infinities */
}

/* _wrap of tracker_batch.py: (a + pi) fmod 2pi, moved into [0, 2pi) by adding 2pi
   where negative and +0.0 elsewhere (so -0.0 turns +0.0), minus pi. */
static inline double wrap(double a) {
    double r = fmod_two_pi(a + PI);
    r += (r < 0.0) ? TWO_PI : 0.0;
    return r - PI;
}

static double rd(int64_t base, int64_t offset) {
    return *(const double *)(intptr_t)(base + offset);
}

static int rb(int64_t base, int64_t offset) {
    return *(const uint8_t *)(intptr_t)(base + offset) != 0;
}

/* Neumaier's compensated step: *sum += x, its rounding error into *err. */
static inline void add_exact(double *sum, double *err, double x) {
    double old = *sum;
    *sum += x;
    *err += (old - *sum) + x;
}

/* math.hypot(x, y) of CPython 3.11 (mathmodule.c vector_norm for two coordinates):
   power-of-two scaling, Veltkamp-Dekker squares, compensated sums, one differential
   correction of the square root. The tracker's ball speed takes it, so that the numbers
   are the same on every platform (libm's hypot differs from it in the last bit at times);
   py_hypot of tracker_batch.py is its NumPy form. */
static double py_hypot(double x, double y) {
    const double split = 134217729.0; /* 2^27 + 1 */
    double v[2] = {fabs(x), fabs(y)}, max = 0.0;
    if (v[0] > max) max = v[0];
    if (v[1] > max) max = v[1];
    if (isinf(max)) return max;
    if (isnan(v[0]) || isnan(v[1])) return NAN;
    if (max == 0.0) return max;
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, t, hi, lo, h, d, scale, unscale;
    int e;
    uint64_t bits;
    memcpy(&bits, &max, sizeof bits);
    const int biased = (int)(bits >> 52); /* max > 0: no sign bit */
    if (biased >= 1 && biased <= 2044) { /* frexp and ldexp by the exponent bits */
        e = biased - 1022;
        bits = (uint64_t)(1023 - e) << 52;
        memcpy(&scale, &bits, sizeof scale);
        bits = (uint64_t)(1023 + e) << 52;
        memcpy(&unscale, &bits, sizeof unscale); /* 1 / scale, exactly */
    } else {
        frexp(max, &e);
        scale = ldexp(1.0, -e); /* overflows where e < -1023: not used there */
        unscale = 0.0;
    }
    if (e < -1023) { /* ldexp(1, -e) would overflow: divide by max instead */
        for (int i = 0; i < 2; ++i) {
            d = v[i] / max;
            add_exact(&csum, &frac1, d * d);
        }
        return max * sqrt(csum - 1.0 + frac1);
    }
    for (int i = 0; i < 2; ++i) {
        d = v[i] * scale;
        t = d * split;
        hi = t - (t - d);
        lo = d - hi;
        add_exact(&csum, &frac1, hi * hi);
        add_exact(&csum, &frac2, 2.0 * hi * lo);
        frac3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    t = h * split;
    hi = t - (t - h);
    lo = h - hi;
    add_exact(&csum, &frac1, -hi * hi);
    add_exact(&csum, &frac2, -2.0 * hi * lo);
    add_exact(&csum, &frac3, -lo * lo);
    d = csum - 1.0 + (frac1 + frac2 + frac3);
    h += d / (2.0 * h);
    /* h / scale: a product by the exact inverse power of two rounds the same */
    return unscale != 0.0 ? h * unscale : h / scale;
}

double tb_py_hypot(double x, double y) { return py_hypot(x, y); }

/* _ball_predict of tracker_batch.py for one field: constant velocity where dt <= 0, at rest
   where the speed is 0, else the friction model. */
static void ball_predict(double x, double y, double vx, double vy, double dt, double decel,
                         double out[4]) {
    if (decel <= 0.0 || dt <= 0.0) {
        out[0] = x + vx * dt;
        out[1] = y + vy * dt;
        out[2] = vx;
        out[3] = vy;
        return;
    }
    double speed = py_hypot(vx, vy);
    if (speed == 0.0) {
        out[0] = x;
        out[1] = y;
        out[2] = 0.0;
        out[3] = 0.0;
        return;
    }
    double tau = np_minimum(dt, speed / decel);
    double travelled = speed * tau - 0.5 * decel * tau * tau;
    double new_speed = speed - decel * tau;
    double ux = vx / speed;
    double uy = vy / speed;
    out[0] = x + ux * travelled;
    out[1] = y + uy * travelled;
    out[2] = ux * new_speed;
    out[3] = uy * new_speed;
}

static void update_ball(const tb_tracker *s, int64_t k, double t, double zx, double zy) {
    const double r = s->ball_r;
    double nx, ny, nvx, nvy, na, nb, nc;
    int keep = 0;
    if (t - s->btm[k] > s->ball_timeout || !s->bseen[k]) {
        /* A new track (first sight or after a timeout). */
        nx = zx;
        ny = zy;
        nvx = 0.0;
        nvy = 0.0;
        na = r;
        nb = 0.0;
        nc = s->ball_init_var;
    } else {
        const double q = s->ball_q;
        double dt = t - s->bt[k];
        if (dt < 0.0) { /* older than the track (another camera lags) */
            s->stale_measurements[k] += 1;
            return;
        }
        double p[4];
        ball_predict(s->bx[k], s->by[k], s->bvx[k], s->bvy[k], dt, s->ball_decel, p);
        double a = s->ba[k], b = s->bb[k], c = s->bc[k];
        double dt2 = dt * dt;
        double pa = a + 2.0 * dt * b + dt2 * c + q * dt2 * dt / 3.0;
        double pb = b + dt * c + 0.5 * q * dt2;
        double pc = c + q * dt;
        double ix = zx - p[0];
        double iy = zy - p[1];
        double sv = pa + r;
        if ((ix * ix + iy * iy) / sv > s->ball_gate) {
            s->ball_outliers[k] += 1;
            double px = s->pend_x[k], py = s->pend_y[k];
            double gap = t - s->pend_t[k];
            if (s->pend_valid[k] && gap > 0.0 && gap <= s->ball_window &&
                py_hypot(zx - px, zy - py) <= s->ball_max_speed * gap) {
                /* Two consistent outliers (the ball was kicked): restart from them. */
                s->ball_resets[k] += 1;
                nx = zx;
                ny = zy;
                nvx = (zx - px) / gap;
                nvy = (zy - py) / gap;
                na = r;
                nb = r / gap;
                nc = 2.0 * r / (gap * gap);
            } else {
                /* Keep the prediction; the measurement becomes the pending outlier. */
                keep = 1;
                nx = p[0];
                ny = p[1];
                nvx = p[2];
                nvy = p[3];
                na = pa;
                nb = pb;
                nc = pc;
                s->pend_x[k] = zx;
                s->pend_y[k] = zy;
                s->pend_t[k] = t;
            }
        } else {
            double ka = pa / sv;
            double kb = pb / sv;
            nx = p[0] + ka * ix;
            ny = p[1] + ka * iy;
            nvx = p[2] + kb * ix;
            nvy = p[3] + kb * iy;
            na = pa - ka * pa;
            nb = pb - ka * pb;
            nc = pc - kb * pb;
        }
    }
    s->bx[k] = nx;
    s->by[k] = ny;
    s->bvx[k] = nvx;
    s->bvy[k] = nvy;
    s->ba[k] = na;
    s->bb[k] = nb;
    s->bc[k] = nc;
    s->bt[k] = t;
    if (!keep) s->btm[k] = t;
    s->bseen[k] = 1;
    s->pend_valid[k] = (uint8_t)keep;
}

static void update_robot(const tb_tracker *s, int64_t k, int64_t j, double t, double zx,
                         double zy, double zw) {
    const int64_t kn = s->n_fields * s->n_robots;
    const int64_t o = k * s->n_robots + j;
    double *st = s->robot + o; /* row i at st[i * kn] */
    double dt = t - s->robot_t[o];
    int is_new = dt > s->robot_timeout || !s->robot_seen[o];
    if (!is_new && dt < 0.0) { /* older than the track (another camera lags) */
        s->stale_measurements[k] += 1;
        return;
    }
    int no_yaw = isnan(zw);
    double tx = st[0], ty = st[kn], tw = st[2 * kn];
    double vx = st[3 * kn], vy = st[4 * kn], vw = st[5 * kn];
    double mx = tx + vx * dt;
    double my = ty + vy * dt;
    double mw = tw + vw * dt;
    double ix = zx - mx;
    double iy = zy - my;
    double iw = no_yaw ? 0.0 : wrap(zw - mw);
    if (ix * ix + iy * iy > s->robot_reset2) {
        if (!is_new) s->robot_resets[k] += 1;
        is_new = 1;
    }
    if (is_new) {
        st[0] = zx;
        st[kn] = zy;
        st[2 * kn] = no_yaw ? 0.0 : zw;
        st[3 * kn] = 0.0;
        st[4 * kn] = 0.0;
        st[5 * kn] = 0.0;
        st[6 * kn] = s->robot_r[0];
        st[7 * kn] = no_yaw ? s->robot_init_yaw_var_no_yaw : s->robot_r[1];
        st[8 * kn] = 0.0;
        st[9 * kn] = 0.0;
        st[10 * kn] = s->robot_init_rate_var[0];
        st[11 * kn] = s->robot_init_rate_var[1];
    } else {
        /* Predict the covariance blocks (continuous white-noise acceleration), then
           update; no yaw update where the yaw is unknown (gains 0). */
        double dt2 = dt * dt;
        double dt3 = dt2 * dt / 3.0;
        double hdt2 = 0.5 * dt2;
        double ka[2], kb[2];
        for (int i = 0; i < 2; ++i) {
            double q = s->robot_q[i];
            double a0 = st[(6 + i) * kn], b0 = st[(8 + i) * kn], c0 = st[(10 + i) * kn];
            double a = a0 + 2.0 * dt * b0 + dt2 * c0 + q * dt3;
            double b = b0 + dt * c0 + q * hdt2;
            double c = c0 + q * dt;
            double sv = a + s->robot_r[i];
            ka[i] = a / sv;
            kb[i] = b / sv;
            if (i == 1 && no_yaw) ka[1] = kb[1] = 0.0;
            st[(6 + i) * kn] = a - ka[i] * a;
            st[(8 + i) * kn] = b - ka[i] * b;
            st[(10 + i) * kn] = c - kb[i] * b;
        }
        st[0] = mx + ka[0] * ix;
        st[kn] = my + ka[0] * iy;
        st[2 * kn] = wrap(mw + ka[1] * iw);
        st[3 * kn] = vx + kb[0] * ix;
        st[4 * kn] = vy + kb[0] * iy;
        st[5 * kn] = vw + kb[1] * iw;
    }
    s->robot_t[o] = t;
    s->robot_seen[o] = 1;
}

/* reset of tracker_batch.py for field k, counters kept (a confirmed backward clock jump). */
static void forget(const tb_tracker *s, int64_t k) {
    const int64_t n = s->n_robots, kn = s->n_fields * n;
    for (int64_t j = 0; j < n; ++j) {
        for (int r = 0; r < 12; ++r) s->robot[r * kn + k * n + j] = 0.0;
        s->robot_t[k * n + j] = 0.0;
        s->robot_seen[k * n + j] = 0;
    }
    double *ball[] = {s->bx, s->by, s->bvx, s->bvy, s->ba, s->bb, s->bc,
                      s->bt, s->btm, s->pend_x, s->pend_y, s->pend_t};
    for (int r = 0; r < 12; ++r) ball[r][k] = 0.0;
    s->bseen[k] = 0;
    s->pend_valid[k] = 0;
    for (int64_t c = 0; c < s->n_cameras; ++c) s->camera_t[k * s->n_cameras + c] = NAN;
    s->t_last[k] = NAN;
}

/* Within the bounds: false for NaN. */
static int plausible(double x, double y, double bound) {
    return fabs(x) <= bound && fabs(y) <= bound;
}

/* The frame checks of update (tracker_batch.py): 1 to apply the frame at t, 0 to drop it
   (counted by kind). */
static int accept_frame(const tb_tracker *s, int64_t k, int64_t cam, double t) {
    if (!isfinite(t)) {
        s->bad_times[k] += 1;
        return 0;
    }
    const double tl = s->t_last[k];
    if (fabs(t - tl) > s->max_jump) { /* NaN (no frame yet) compares false */
        if (!(fabs(t - s->jump_t[k]) <= s->max_jump)) {
            s->clock_outliers[k] += 1; /* a single jump: held back, not applied */
            s->jump_t[k] = t;
            return 0;
        }
        s->clock_jumps[k] += 1; /* two consistent frames: the clock did jump */
        if (t < tl) forget(s, k);
    }
    double *ct = s->camera_t + k * s->n_cameras + cam;
    if (t <= *ct) { /* NaN (no frame yet) compares false */
        s->stale_frames[k] += 1;
        return 0;
    }
    s->frames[k] += 1;
    *ct = t;
    if (!(t <= s->t_last[k])) s->t_last[k] = t;
    s->jump_t[k] = NAN;
    return 1;
}

void tb_update(const tb_tracker *s, const tb_frame *f) {
    const int64_t *fields = (const int64_t *)(intptr_t)f->fields;
    const int64_t n = s->n_robots;
    const double bound = s->max_pos;
    for (int64_t i = 0; i < f->m; ++i) {
        if (!rb(f->present, i * f->present_s)) continue;
        const int64_t k = fields ? fields[i] : i;
        const double t = rd(f->t, i * f->t_s);
        const int64_t cam = f->camera ? *(const int64_t *)(intptr_t)(f->camera + i * f->camera_s) : 0;
        if (!accept_frame(s, k, cam, t)) continue;
        if (rb(f->ball_seen, i * f->ball_seen_s)) {
            int64_t b = i * f->ball_xy_s0;
            double zx = rd(f->ball_xy, b), zy = rd(f->ball_xy, b + f->ball_xy_s1);
            if (plausible(zx, zy, bound))
                update_ball(s, k, t, zx, zy);
            else
                s->bad_positions[k] += 1;
        }
        for (int64_t j = 0; j < n; ++j) {
            if (!rb(f->robot_seen, i * f->robot_seen_s0 + j * f->robot_seen_s1)) continue;
            int64_t b = i * f->robot_xy_s0 + j * f->robot_xy_s1;
            double zx = rd(f->robot_xy, b), zy = rd(f->robot_xy, b + f->robot_xy_s2);
            double zw = rd(f->robot_yaw, i * f->robot_yaw_s0 + j * f->robot_yaw_s1);
            if (!plausible(zx, zy, bound))
                s->bad_positions[k] += 1;
            else if (isinf(zw))
                s->bad_orientations[k] += 1;
            else
                update_robot(s, k, j, t, zx, zy, zw);
        }
    }
}

void tb_world(const tb_tracker *s, const tb_query *q) {
    const int64_t *fields = (const int64_t *)(intptr_t)q->fields;
    const int64_t n = s->n_robots, kn = s->n_fields * n;
    double *ball = (double *)(intptr_t)q->ball;
    uint8_t *ball_visible = (uint8_t *)(intptr_t)q->ball_visible;
    double *robots = (double *)(intptr_t)q->robots;
    uint8_t *robot_visible = (uint8_t *)(intptr_t)q->robot_visible;
    for (int64_t i = 0; i < q->m; ++i) {
        const int64_t k = fields ? fields[i] : i;
        const double t_now = rd(q->t_now, i * q->t_now_s);
        /* The ball (a ball never seen has a zero state and predicts to the origin). */
        double tm = s->btm[k];
        double dt = np_minimum(t_now, tm + s->ball_max_ext) - s->bt[k];
        double p[4];
        ball_predict(s->bx[k], s->by[k], s->bvx[k], s->bvy[k], dt, s->ball_decel, p);
        double *bo = ball + 6 * i;
        bo[0] = p[0];
        bo[1] = p[1];
        bo[2] = 0.0;
        bo[3] = p[2];
        bo[4] = p[3];
        bo[5] = 0.0;
        ball_visible[i] = (uint8_t)(s->bseen[k] && t_now - tm <= s->ball_timeout);
        /* Robots (a robot never seen has a zero state, which predicts to a zero row). */
        for (int64_t j = 0; j < n; ++j) {
            const int64_t o = k * n + j;
            const double *st = s->robot + o;
            double ts = s->robot_t[o];
            double rdt = np_fmin(t_now, ts + s->robot_max_ext) - ts;
            double *ro = robots + 6 * (i * n + j);
            double vx = st[3 * kn], vy = st[4 * kn], vw = st[5 * kn];
            ro[0] = st[0] + vx * rdt;
            ro[1] = st[kn] + vy * rdt;
            ro[2] = wrap(st[2 * kn] + vw * rdt);
            ro[3] = vx;
            ro[4] = vy;
            ro[5] = vw;
            robot_visible[i * n + j] =
                (uint8_t)(s->robot_seen[o] && t_now - ts <= s->robot_timeout);
        }
    }
}
