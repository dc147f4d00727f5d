/*
 * The robot's firmware model, hot path (C99). See firmware.h and firmware_model/firmware.py.
 *
 * Every floating-point expression here is written in the same order as its NumPy twin in
 * firmware.py and compiled without contraction (-ffp-contract=off), so that the C and NumPy
 * backends agree bit for bit. No allocation, no global state.
 */
#include "firmware.h"

#include <math.h>
#include <string.h>

size_t fw_params_size(void) { return sizeof(fw_params); }

size_t fw_buffers_size(void) { return sizeof(fw_buffers); }

static int32_t clampi(int32_t x, int32_t lo, int32_t hi) {
    return x > hi ? hi : (x < lo ? lo : x);
}

#if (defined(__GNUC__) || defined(__clang__)) && !defined(FW_SCALAR)
/*
 * The motor control module, two wheels side by side: GCC / Clang vector extensions (an SSE2
 * register on x86-64, NEON on arm64; any target lowers them). Lane j is wheel k + j, and
 * every lane runs the scalar loop's operations (the #else branch, kept for other compilers
 * and selectable with -DFW_SCALAR) on that wheel in the same order: +, -, *, / of vectors
 * are IEEE lane by lane, and without contraction (-ffp-contract=off) nothing fuses. What
 * the scalar loop branches on (the clamps, sign(), floor_fast()'s int64 truncation, the
 * anti-windup hold) is a select here (both operands computed, the result's bits those of
 * the chosen one), so the tick loop has no data-dependent branch to mispredict: the
 * scalar loop's clamps and hold mispredicted often enough to cost more than the
 * arithmetic. Same bits for every input, up to which NaN comes out where two different
 * NaNs meet (the scalar code's pick depends on the compiler's operand order too).
 */
#if FW_WHEELS % 2
#error "the vector motor loop takes the wheels two by two"
#endif
typedef double fw_vec __attribute__((vector_size(2 * sizeof(double))));
typedef int64_t fw_mask __attribute__((vector_size(2 * sizeof(double))));

static inline fw_vec vsplat(double x) {
    const fw_vec v = {x, x};
    return v;
}

static inline fw_vec vload(const double *x) {
    fw_vec v;
    memcpy(&v, x, sizeof v);
    return v;
}

static inline void vstore(double *x, fw_vec v) { memcpy(x, &v, sizeof v); }

/* m ? a : b lane by lane (m: all ones or all zeros per lane, as a comparison gives) */
static inline fw_vec vsel(fw_mask m, fw_vec a, fw_vec b) {
    return (fw_vec)((m & (fw_mask)a) | (~m & (fw_mask)b));
}

/* clamp() */
static inline fw_vec vclamp(fw_vec x, fw_vec lo, fw_vec hi) {
    return vsel((fw_mask)(x > hi), hi, vsel((fw_mask)(x < lo), lo, x));
}

/* sign(): 1.0, -1.0 or +0.0 (NaN: +0.0) */
static inline fw_vec vsign(fw_vec x) {
    const fw_vec zero = vsplat(0.0);
    return vsel((fw_mask)(x > zero), vsplat(1.0), vsel((fw_mask)(x < zero), vsplat(-1.0), zero));
}

/*
 * floor_fast(), bit for bit: for |x| < 2^52, r = (x + s) - s with s = copysign(2^52, x) is
 * x rounded to an integer (x + s lies where the spacing of doubles is 1; both steps are
 * exact but the rounding, to nearest as every expression here assumes), and r - 1 where
 * r > x is floor(x); a zero comes out +0.0, as
 * floor_fast()'s (double)(int64_t)x gives (x = -0.0 included). |x| >= 2^52, infinities
 * and NaN: x itself, which is what floor() returns for them.
 */
static inline fw_vec vfloor(fw_vec x) {
    const fw_vec big = vsplat(4503599627370496.0);
    const fw_mask sign_bit = (fw_mask)vsplat(-0.0);
    const fw_vec s = (fw_vec)(((fw_mask)x & sign_bit) | (fw_mask)big);
    const fw_vec r = (x + s) - s;
    const fw_vec f = vsel((fw_mask)(r > x), r - vsplat(1.0), r);
    const fw_vec ax = (fw_vec)((fw_mask)x & ~sign_bit);
    return vsel((fw_mask)(ax < big), f, x);
}

/* Wheels k and k + 1 for one physics step. */
static void motor_pair(const fw_params *p, const fw_buffers *b, int32_t k) {
    const int32_t ticks = p->ticks;
    const fw_vec s = vload(b->wheel_speed + k);
    const fw_vec w_motor = s * vsplat(p->motor_rad_s_per_mps);
    const fw_vec increment = s * vsplat(p->counts_per_tick_per_mps);
    const fw_vec setpoint = vload(b->setpoint + k);
    const fw_vec feed_forward = vsplat(p->kff) * setpoint;
    const fw_vec friction = vsplat(p->friction_torque) * vsign(w_motor);
    const fw_vec kp = vsplat(p->kp), ki_dt = vsplat(p->ki_dt), kd_rate = vsplat(p->kd_rate);
    const fw_vec per_count = vsplat(p->wheel_rad_s_per_count);
    const fw_vec battery = vsplat(p->battery_voltage), resistance = vsplat(p->resistance);
    const fw_vec kt = vsplat(p->torque_constant);
    const fw_vec back_emf = kt * w_motor; /* p->torque_constant * w_motor, every tick */
    const fw_vec gear = vsplat(p->force_per_motor_torque);
    const fw_vec one = vsplat(1.0), minus_one = vsplat(-1.0), zero = vsplat(0.0);
    const fw_vec ilim = vsplat(p->current_limit), neg_ilim = vsplat(-p->current_limit);
    const fw_vec tlim = vsplat(p->traction_limit), neg_tlim = vsplat(-p->traction_limit);
    const fw_vec intlim = vsplat(p->integral_limit), neg_intlim = vsplat(-p->integral_limit);
    fw_vec fraction = vload(b->encoder_fraction + k);
    fw_vec integral = vload(b->integral + k);
    fw_vec prev_error = vload(b->prev_error + k);
    fw_vec duty = zero, current = zero, measured = zero, total = zero;
    for (int32_t t = 0; t < ticks; ++t) {
        /* encoder: whole counts this tick */
        fraction = fraction + increment;
        const fw_vec counts = vfloor(fraction);
        fraction = fraction - counts;
        measured = counts * per_count;
        /* PID + feed-forward */
        const fw_vec error = setpoint - measured;
        const fw_vec u = feed_forward + kp * error + integral + kd_rate * (error - prev_error);
        duty = vclamp(u, minus_one, one);
        /* DC motor, quasi-static */
        const fw_vec voltage = duty * battery;
        const fw_vec i_raw = (voltage - back_emf) / resistance;
        current = vclamp(i_raw, neg_ilim, ilim);
        const fw_vec torque = kt * current - friction;
        const fw_vec f_raw = torque * gear;
        const fw_vec force = vclamp(f_raw, neg_tlim, tlim);
        /* anti-windup: hold the integral while saturated in the error's direction */
        const fw_mask upper =
            (fw_mask)(u > one) | (fw_mask)(i_raw > ilim) | (fw_mask)(f_raw > tlim);
        const fw_mask lower =
            (fw_mask)(u < minus_one) | (fw_mask)(i_raw < neg_ilim) | (fw_mask)(f_raw < neg_tlim);
        const fw_mask hold = (upper & (fw_mask)(error > zero)) | (lower & (fw_mask)(error < zero));
        integral = vsel(hold, integral, vclamp(integral + ki_dt * error, neg_intlim, intlim));
        prev_error = error;
        total = total + force;
    }
    vstore(b->encoder_fraction + k, fraction);
    vstore(b->integral + k, integral);
    vstore(b->prev_error + k, prev_error);
    vstore(b->duty + k, duty);
    vstore(b->current + k, current);
    vstore(b->measured + k, measured);
    vstore(b->wheel_force + k, total * vsplat(p->inv_ticks));
}

/* The motor control module of robot i: its wheels two by two. */
static void motor_step(const fw_params *p, const fw_buffers *b, int32_t i) {
    for (int32_t j = 0; j < FW_WHEELS; j += 2) motor_pair(p, b, FW_WHEELS * i + j);
}
#else
static double clamp(double x, double lo, double hi) { return x > hi ? hi : (x < lo ? lo : x); }

static double sign(double x) { return (double)((x > 0.0) - (x < 0.0)); }

/* floor() without a libm call (at -O2 without SSE4.1 there is no rounding instruction);
 * equal to floor() (up to the sign of a zero) for |x| < 2^52, beyond which any double is
 * whole; NaN and infinities go to floor(). */
static double floor_fast(double x) {
    if (!(fabs(x) < 4503599627370496.0)) return floor(x);
    const double t = (double)(int64_t)x;
    return t > x ? t - 1.0 : t;
}

/* The motor control module of one robot without vector extensions: each wheel
 * independent, ticks innermost. */
static void motor_step(const fw_params *p, const fw_buffers *b, int32_t i) {
    const int32_t ticks = p->ticks;
    for (int32_t j = 0; j < FW_WHEELS; ++j) {
        const int32_t k = FW_WHEELS * i + j;
        const double s = b->wheel_speed[k];
        const double w_motor = s * p->motor_rad_s_per_mps;
        const double increment = s * p->counts_per_tick_per_mps;
        const double setpoint = b->setpoint[k];
        const double feed_forward = p->kff * setpoint;
        const double friction = p->friction_torque * sign(w_motor);
        double fraction = b->encoder_fraction[k];
        double integral = b->integral[k];
        double prev_error = b->prev_error[k];
        double duty = 0.0, current = 0.0, measured = 0.0, total = 0.0;
        for (int32_t t = 0; t < ticks; ++t) {
            /* encoder: whole counts this tick */
            fraction = fraction + increment;
            const double counts = floor_fast(fraction);
            fraction = fraction - counts;
            measured = counts * p->wheel_rad_s_per_count;
            /* PID + feed-forward */
            const double error = setpoint - measured;
            const double u = feed_forward + p->kp * error + integral
                             + p->kd_rate * (error - prev_error);
            duty = clamp(u, -1.0, 1.0);
            /* DC motor, quasi-static */
            const double voltage = duty * p->battery_voltage;
            const double i_raw = (voltage - p->torque_constant * w_motor) / p->resistance;
            current = clamp(i_raw, -p->current_limit, p->current_limit);
            const double torque = p->torque_constant * current - friction;
            const double f_raw = torque * p->force_per_motor_torque;
            const double force = clamp(f_raw, -p->traction_limit, p->traction_limit);
            /* anti-windup: hold the integral while saturated in the error's direction */
            const int upper = u > 1.0 || i_raw > p->current_limit || f_raw > p->traction_limit;
            const int lower =
                u < -1.0 || i_raw < -p->current_limit || f_raw < -p->traction_limit;
            if (!((upper && error > 0.0) || (lower && error < 0.0))) {
                integral = clamp(integral + p->ki_dt * error, -p->integral_limit,
                                 p->integral_limit);
            }
            prev_error = error;
            total = total + force;
        }
        b->encoder_fraction[k] = fraction;
        b->integral[k] = integral;
        b->prev_error[k] = prev_error;
        b->duty[k] = duty;
        b->current[k] = current;
        b->measured[k] = measured;
        b->wheel_force[k] = total * p->inv_ticks;
    }
}
#endif

void fw_step(const fw_params *p, const fw_buffers *b) {
    const int32_t n = p->n_robots;
    const int32_t ticks = p->ticks;
    for (int32_t i = 0; i < n; ++i) {
        /* Motor control module. */
        motor_step(p, b, i);
        /* Kicker: boost converter at constant power, fire on the tick it may. */
        double v = b->capacitor_voltage[i];
        b->kick_speed[i] = 0.0;
        b->kick_chip[i] = 0;
        for (int32_t t = 0; t < ticks; ++t) {
            const double v2 = v * v + p->charge_v2_per_tick;
            v = v2 >= p->capacitor_full_v2 ? p->capacitor_full_v : sqrt(v2);
            if (b->armed[i] && b->kick_power[i] >= p->min_kick_power && v >= p->ready_v
                && (b->forced[i] || b->ball_sensor[i])) {
                const int32_t power = b->kick_power[i];
                b->kick_speed[i] = b->chip[i] ? p->chip_speed[power] : p->straight_speed[power];
                b->kick_chip[i] = b->chip[i];
                b->armed[i] = 0;
                v = 0.0;
            }
        }
        b->capacitor_voltage[i] = v;
    }
}

void fw_receive(const fw_params *p, const fw_buffers *b) {
    for (int32_t i = 0; i < p->n_robots; ++i) {
        const int32_t *c = b->command + FW_CMD_FIELDS * i;
        double *sp = b->setpoint + FW_WHEELS * i;
        if (!c[0]) {
            /* communication module: no valid command this frame, keep the last one ... */
            if (b->missed[i] < p->watchdog_frames) b->missed[i] += 1;
            if (b->missed[i] >= p->watchdog_frames) {
                /* ... until the watchdog stops the robot */
                for (int32_t j = 0; j < FW_WHEELS; ++j) sp[j] = 0.0;
                b->dribbler_speed[i] = 0.0;
                b->armed[i] = 0;
            }
            continue;
        }
        b->missed[i] = 0;
        /* command module (fields clamped to the wire ranges for memory safety) */
        const int32_t speed = clampi(c[1], 0, p->speed_max);
        int32_t direction = c[2] % FW_DIRECTION_STEPS;
        if (direction < 0) direction += FW_DIRECTION_STEPS;
        const int32_t dribble = clampi(c[3], 0, p->dribble_max);
        const int32_t angular = clampi(c[5], 0, p->angular_speed_max);
        const int32_t power = clampi(c[6], 0, p->kick_power_max);
        const int32_t mode = c[7];
        const double v = speed * p->mm_to_m;
        const double vx = v * p->cos_table[direction];
        const double vy = v * p->sin_table[direction];
        double w = angular * p->deg_to_rad;
        if (c[4]) w = -w;
        double peak = 0.0;
        for (int32_t j = 0; j < FW_WHEELS; ++j) {
            const double s =
                vx * p->wheel_matrix[j][0] + vy * p->wheel_matrix[j][1] + w * p->wheel_matrix[j][2];
            sp[j] = s * p->inv_wheel_radius;
            const double a = fabs(sp[j]);
            if (a > peak) peak = a;
        }
        if (peak > p->max_wheel_rad_s) {
            const double scale = p->max_wheel_rad_s / peak;
            for (int32_t j = 0; j < FW_WHEELS; ++j) sp[j] = sp[j] * scale;
        }
        b->dribbler_speed[i] = dribble * p->dribbler_rad_s_per_level;
        b->armed[i] = (mode & FW_KICK_ARM) != 0;
        b->chip[i] = (mode & FW_KICK_CHIP) != 0;
        b->forced[i] = (mode & FW_KICK_FORCED) != 0;
        b->kick_power[i] = power;
    }
}

/* The communication module's sequence check (firmware.h); the NumPy twin is firmware.py's
 * _stage_numpy. */
void fw_stage(int32_t n, int32_t m, const int32_t *rows, const int32_t *sequence,
              int32_t *command, int32_t *last_sequence, const int32_t *missed,
              int32_t watchdog_frames, int64_t *stale) {
    for (int32_t i = 0; i < n; ++i) {
        int32_t last = last_sequence[i];
        if (missed[i] > 0 && missed[i] >= watchdog_frames) last = -1;
        const int32_t *taken = NULL;
        for (int32_t f = 0; f < m; ++f) {
            const int32_t *r = rows + ((int64_t)f * n + i) * FW_CMD_FIELDS;
            const int32_t s = sequence[(int64_t)f * n + i];
            if (!r[0]) continue;
            if (s >= 0) {
                if (last >= 0 && ((last - s) & 0xFFFF) < 0x8000) {
                    stale[i] += 1;
                    continue;
                }
                last = s & 0xFFFF;
            }
            taken = r;
        }
        last_sequence[i] = last;
        int32_t *c = command + (int64_t)i * FW_CMD_FIELDS;
        for (int32_t j = 0; j < FW_CMD_FIELDS; ++j) c[j] = taken ? taken[j] : 0;
    }
}
