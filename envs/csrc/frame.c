/*
 * One command frame of the simulator in one call (C99). See frame.h, envs/core.py (the
 * Python reference loop, FieldPhysics.frame_python in envs/physics.py) and envs/ball.py (BallPhysics, whose
 * pre_step / dribble / sensor / kick_from_robot are ported here expression by expression).
 *
 * No allocation, no global state; MuJoCo is called through its public API only.
 */
#include "frame.h"

#include <math.h>

size_t sim_params_size(void) { return sizeof(sim_params); }

size_t sim_ball_size(void) { return sizeof(sim_ball); }

size_t sim_kick_size(void) { return sizeof(sim_kick); }

size_t sim_context_size(void) { return sizeof(sim_context); }

size_t sim_fw_params_size(void) { return sizeof(fw_params); }

size_t sim_fw_buffers_size(void) { return sizeof(fw_buffers); }

int sim_header_version(void) { return mjVERSION_HEADER; }

/*
 * BallPhysics.sensor: every robot's geometric ball sensor.
 *
 * A robot whose squared distance to the ball, d2 = dx * dx + dy * dy, exceeds
 * far2 = 2 R, R = M^2 + half_width^2, M = max(|front|, |sensor_far|), is told 0 without its
 * cos / sin: the answer the full test gives. For it to see the ball the computed along and
 * across must lie within M and half_width. They are the exact c dx + s dy and c dy - s dx
 * (c, s: the computed cos and sin, c^2 + s^2 >= 1 - 4u, u = 2^-53) to within 2.1 u D
 * (D^2 = dx^2 + dy^2 exactly), so (1 - 4u) D^2 <= (M + 2.1 u D)^2 + (half_width +
 * 2.1 u D)^2, which gives D^2 <= R (1 + 10u); but d2 > far2 means D^2 > 1.9 R. The bound
 * needs no underflow: far2 below 1e-200 (or NaN) turns the shortcut off. An overflowing
 * d2 (+inf) skips too: along or across is then out of range, infinite or NaN.
 */
static void ball_sensor(const sim_params *p, const mjtNum *qp, uint8_t *out) {
    const int32_t b = p->ball_qpos;
    const double bx = qp[b], by = qp[b + 1], bz = qp[b + 2];
    if (bz > p->z_ground) {
        for (int32_t i = 0; i < p->n_robots; ++i) out[i] = 0;
        return;
    }
    const double front2 = p->front * p->front, far_2 = p->sensor_far * p->sensor_far;
    const double r2 = 2.0 * ((front2 > far_2 ? front2 : far_2) + p->half_width * p->half_width);
    const double far2 = r2 > 1e-200 ? r2 : INFINITY;
    for (int32_t i = 0; i < p->n_robots; ++i) {
        const double dx = bx - qp[3 * i];
        const double dy = by - qp[3 * i + 1];
        if (dx * dx + dy * dy > far2) {
            out[i] = 0;
            continue;
        }
        const double yaw = qp[3 * i + 2];
        const double c = cos(yaw);
        const double s = sin(yaw);
        const double along = c * dx + s * dy;
        const double across = c * dy - s * dx;
        out[i] = along >= p->front && along <= p->sensor_far && fabs(across) <= p->half_width;
    }
}

/* BallPhysics.kick_from_robot (kicker config's chip angle, robot velocity added) + kick. */
static void kick_from_robot(const sim_params *p, sim_ball *st, const mjtNum *qp, mjtNum *qv,
                            int32_t k, double speed, int chip) {
    const double yaw = qp[3 * k + 2];
    double vx, vy, vz;
    if (chip) {
        const double h = speed * p->chip_cos;
        vx = h * cos(yaw);
        vy = h * sin(yaw);
        vz = speed * p->chip_sin;
    } else {
        vx = speed * cos(yaw);
        vy = speed * sin(yaw);
        vz = 0.0;
    }
    const double rvx = qv[3 * k], rvy = qv[3 * k + 1], om = qv[3 * k + 2];
    vx = vx + (rvx - om * p->kick_arm * sin(yaw));
    vy = vy + (rvy + om * p->kick_arm * cos(yaw));
    const int32_t a = p->ball_qvel;
    qv[a] = vx;
    qv[a + 1] = vy;
    qv[a + 2] = vz;
    qv[a + 3] = qv[a + 4] = qv[a + 5] = 0.0;
    st->v_switch = p->switch_ratio * sqrt(vx * vx + vy * vy);
    st->ex = vx;
    st->ey = vy;
    st->hops = 0;
    st->in_flight = vz > p->vz_impact || !(qp[p->ball_qpos + 2] <= p->z_ground);
}

/* BallPhysics.pre_step: the ball's applied force (and bounce) for the coming mj_step2. */
static void ball_pre_step(const sim_params *p, sim_ball *st, mjtNum *qp, mjtNum *qv,
                          mjtNum *xf) {
    const int32_t a = p->ball_qvel, fb = p->ball_xfrc, zi = p->ball_qpos + 2;
    if (st->n_held) {
        for (int32_t j = 0; j < st->n_held; ++j) {
            const int32_t rb = p->robot_xfrc[st->held[j]];
            xf[rb] = xf[rb + 1] = xf[rb + 5] = 0.0;
        }
        st->n_held = 0;
    }
    double vx = qv[a];
    double vy = qv[a + 1];
    const double vz = qv[a + 2];
    const double z = qp[zi];
    const double h = p->h;
    if (vz < -p->vz_impact && z + vz * h < p->radius) {
        /* the ball meets the floor within this step: bounce or land */
        const double keep = st->hops == 0 ? p->exy_first : p->exy_other;
        vx = vx * keep;
        vy = vy * keep;
        double up = -p->ez * vz;
        if (up < p->v_hop_min) {
            up = 0.0;
            qp[zi] = p->radius;
            st->in_flight = 0;
            st->v_switch = INFINITY; /* a landed chip rolls */
        } else {
            st->hops += 1;
            st->in_flight = 1;
        }
        qv[a] = vx;
        qv[a + 1] = vy;
        qv[a + 2] = up;
        xf[fb] = xf[fb + 1] = 0.0;
        st->ex = vx;
        st->ey = vy;
        return;
    }
    if (z > p->z_ground || vz > p->vz_impact) {
        st->in_flight = 1;
        xf[fb] = xf[fb + 1] = 0.0;
        st->ex = vx;
        st->ey = vy;
        return;
    }
    if (st->in_flight) { /* came down without a bounce (a gentle drop) */
        st->in_flight = 0;
        st->ex = vx;
        st->ey = vy;
        st->v_switch = p->switch_ratio * sqrt(vx * vx + vy * vy);
    }
    const double s2 = vx * vx + vy * vy;
    const double dx = vx - st->ex;
    const double dy = vy - st->ey;
    if (dx * dx + dy * dy > p->impact_tol2) st->v_switch = p->switch_ratio * sqrt(s2);
    if (s2 == 0.0) {
        xf[fb] = xf[fb + 1] = 0.0;
        st->ex = st->ey = 0.0;
        return;
    }
    const double s = sqrt(s2);
    double dv, decel;
    if (s > st->v_switch) {
        dv = p->dv_slide;
        decel = p->d_slide;
    } else {
        dv = p->dv_roll;
        decel = p->d_roll;
    }
    if (s <= dv) {
        qv[a] = qv[a + 1] = 0.0;
        xf[fb] = xf[fb + 1] = 0.0;
        st->ex = st->ey = 0.0;
        return;
    }
    const double k = -p->mass * decel / s;
    xf[fb] = k * vx;
    xf[fb + 1] = k * vy;
    const double scale = 1.0 - dv / s;
    st->ex = vx * scale;
    st->ey = vy * scale;
}

/* BallPhysics.dribble: hold the ball against robot k's front for the coming step; the
 * dribbler runs at drib / p->dribble_full of full speed. */
static void ball_dribble(const sim_params *p, sim_ball *st, const mjtNum *qp, const mjtNum *qv,
                         mjtNum *xf, int32_t k, double drib) {
    const int32_t b = p->ball_qpos, a = p->ball_qvel;
    if (qp[b + 2] > p->z_ground) return;
    const int32_t r = 3 * k;
    const double dx = qp[b] - qp[r];
    const double dy = qp[b + 1] - qp[r + 1];
    if (dx * dx + dy * dy > p->reach2) return;
    const double yaw = qp[r + 2];
    const double c = cos(yaw);
    const double s = sin(yaw);
    const double along = c * dx + s * dy;
    const double across = c * dy - s * dx;
    if (along < p->front || along > p->sensor_far) return;
    if (across > p->half_width || across < -p->half_width) return;
    const double om = qv[r + 2];
    const double ux = qv[a] - (qv[r] - om * dy);
    const double uy = qv[a + 1] - (qv[r + 1] + om * dx);
    const double u_along = c * ux + s * uy;
    const double u_across = c * uy - s * ux;
    const double fraction = drib / p->dribble_full; /* only for a robot that holds it */
    const double f_along = -fraction * p->pull - p->c_rad * u_along;
    const double f_across = -p->k_lat * across - p->c_lat * u_across;
    const double fx = c * f_along - s * f_across;
    const double fy = s * f_along + c * f_across;
    const int32_t fb = p->ball_xfrc;
    xf[fb] = xf[fb] + fx;
    xf[fb + 1] = xf[fb + 1] + fy;
    const int32_t rb = p->robot_xfrc[k];
    xf[rb] = -fx;
    xf[rb + 1] = -fy;
    xf[rb + 5] = dy * fx - dx * fy;
    for (int32_t j = 0; j < st->n_held; ++j) {
        if (st->held[j] == k) return;
    }
    st->held[st->n_held++] = k; /* k < n_robots <= SIM_MAX_ROBOTS: there is room */
}

/* Robot r touched the ball: recorded once per frame, in order of first touch. */
static void touch(const sim_context *c, int32_t r) {
    if (c->touched[r]) return;
    c->touched[r] = 1;
    c->touch_order[(*c->n_touch)++] = r;
}

/* FieldPhysics._scan_contacts: this step's ball-robot contacts. */
static void scan_contacts(const sim_context *c, const mjData *d) {
    const int32_t bg = c->ball_geom;
    for (int i = 0; i < d->ncon; ++i) {
        const int g1 = d->contact[i].geom[0], g2 = d->contact[i].geom[1];
        int32_t r;
        if (g1 == bg) {
            r = c->geom_robot[g2];
        } else if (g2 == bg) {
            r = c->geom_robot[g1];
        } else {
            continue;
        }
        if (r >= 0) {
            touch(c, r);
            *c->last_touch = r;
        }
    }
}

int32_t sim_frame(const sim_context *c, int32_t deliver_step) {
    const mjModel *m = c->m;
    mjData *d = c->d;
    const sim_params *p = c->p;
    sim_ball *st = c->ball;
    const fw_params *fp = c->fw_p;
    const fw_buffers *fb = c->fw_b;
    uint8_t *sensor = c->ball_sensor;
    const int32_t n = p->n_robots;
    int32_t n_kicks = 0;
    for (int32_t i = 0; i < n; ++i) c->touched[i] = 0;
    *c->n_touch = 0;
    *c->last_touch = -1;
    for (int32_t k = 0; k < p->steps; ++k) {
        if (k == deliver_step) fw_receive(fp, fb);
        mj_step1(m, d);
        scan_contacts(c, d);
        mjtNum *qp = d->qpos, *qv = d->qvel, *xf = d->xfrc_applied;
        int armed = 0;
        for (int32_t i = 0; i < n; ++i) armed |= fb->armed[i];
        if (armed) ball_sensor(p, qp, sensor); /* the sensor only matters to an armed kicker */
        fw_step(fp, fb);
        /* a kicker that fired moves the ball only if the ball is at its kick bar; a kick
         * fires only from an armed kicker, so the sensor is this step's */
        for (int32_t i = 0; i < n; ++i) {
            const double speed = fb->kick_speed[i];
            if (!(speed > 0.0) || !sensor[i]) continue;
            const int chip = fb->kick_chip[i] != 0;
            kick_from_robot(p, st, qp, qv, i, speed, chip);
            if (n_kicks < c->max_kicks) {
                sim_kick *e = c->kicks + n_kicks++;
                e->robot = i;
                e->step = k;
                e->chip = chip;
                e->pad_ = 0;
                e->speed = speed;
            }
        }
        ball_pre_step(p, st, qp, qv, xf);
        for (int32_t i = 0; i < n; ++i) {
            const double drib = fb->dribbler_speed[i];
            if (drib > 0.0) ball_dribble(p, st, qp, qv, xf, i, drib);
        }
        mj_step2(m, d);
    }
    for (int32_t j = 0; j < n_kicks; ++j) { /* kicks are touches */
        const int32_t r = c->kicks[j].robot;
        if (!c->touched[r]) *c->last_touch = r;
        touch(c, r);
    }
    return n_kicks;
}

void sim_frame_batch(const sim_context *const *ctx, int32_t n, const int32_t *deliver,
                     const uint8_t *post_receive, int32_t *n_kicks, double *qpos_out,
                     double *qvel_out) {
    for (int32_t i = 0; i < n; ++i) {
        const sim_context *c = ctx[i];
        n_kicks[i] = sim_frame(c, deliver[i]);
        if (post_receive[i]) fw_receive(c->fw_p, c->fw_b);
        const int nq = c->m->nq, nv = c->m->nv;
        const mjtNum *qp = c->d->qpos, *qv = c->d->qvel;
        double *po = qpos_out + (size_t)i * (size_t)nq;
        double *vo = qvel_out + (size_t)i * (size_t)nv;
        for (int j = 0; j < nq; ++j) po[j] = qp[j];
        for (int j = 0; j < nv; ++j) vo[j] = qv[j];
    }
}
