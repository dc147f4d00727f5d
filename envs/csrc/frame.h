/*
 * One 1/60 s command frame of the simulator in one call (C99): the physics-step loop of
 * envs.core.Core (envs/physics.py) with the firmware (firmware_model/csrc/firmware.c), the ball sensor,
 * the kicker's effect on the ball, the ball model (envs/ball.py) and the dribbler.
 *
 * Mirrors the Python reference backend (Core(backend="python"): FieldPhysics.frame_python, envs/ball.py): the same
 * operations in the same order, compiled without contraction (-ffp-contract=off), so that
 * both backends give the same bits. The structs are mirrored by ctypes in
 * envs/_frame_native.py; sim_*_size() let Python check the layout at load time.
 *
 * Layout of the world (envs/scene.py): robot k has qpos[3k:3k+3] = world (x, y, yaw),
 * qvel[3k:3k+3] = world (vx, vy, omega) and ctrl[4k:4k+4]; the ball's free joint follows.
 */
#ifndef ENVS_FRAME_H
#define ENVS_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include <mujoco/mujoco.h>

#include "firmware.h"

#define SIM_MAX_ROBOTS 12

/* Constants of the ball model, sensor, kicker and dribbler, derived once (envs/ball.py). */
typedef struct {
    int32_t n_robots;
    int32_t steps;                  /* physics steps per frame */
    int32_t ball_qpos;              /* first qpos address of the ball's free joint */
    int32_t ball_qvel;              /* first qvel address */
    int32_t ball_xfrc;              /* 6 * ball body id: first xfrc_applied entry */
    int32_t robot_xfrc[SIM_MAX_ROBOTS]; /* 6 * robot body id */
    double h;                       /* physics step, s */
    double mass;                    /* ball mass, kg */
    double radius;                  /* ball radius, m */
    double z_ground;                /* radius + ground tolerance */
    double switch_ratio;            /* sliding to rolling at this fraction of the kick speed */
    double d_slide, d_roll;         /* decelerations, m/s^2 */
    double dv_slide, dv_roll;       /* the same times h */
    double ez;                      /* chip: vertical restitution */
    double exy_first, exy_other;    /* chip: horizontal damping, first / later hops */
    double v_hop_min;               /* the slowest bounce that is still a hop */
    double vz_impact;               /* downward speed that counts as a bounce */
    double impact_tol2;             /* squared velocity change that counts as an impact */
    double front;                   /* robot front distance from its centre */
    double sensor_far;              /* front + radius + sensor margin */
    double half_width;              /* half width of the flat front */
    double reach2;                  /* sensor_far^2 + half_width^2 */
    double pull;                    /* dribbler pull at full speed, N */
    double k_lat, c_lat, c_rad;     /* dribbler lateral spring / damping, radial damping */
    double dribble_full;            /* roller speed at full dribble, rad/s */
    double kick_arm;                /* front + radius: lever of the robot's spin at the ball */
    double chip_cos, chip_sin;      /* cos / sin of the chip angle */
} sim_params;

/* The ball model's state (envs.ball.BallPhysics reads and writes the same struct). */
typedef struct {
    double v_switch;                /* sliding above this speed, rolling below */
    double ex, ey;                  /* the velocity the model expects after the step */
    int32_t hops;                   /* bounces since the last kick */
    int32_t in_flight;
    int32_t n_held;                 /* robots whose xfrc_applied the dribbler wrote */
    int32_t held[SIM_MAX_ROBOTS];   /* their robot indices */
} sim_ball;

/* A kick that hit the ball. */
typedef struct {
    int32_t robot;
    int32_t step;                   /* physics step within the frame */
    int32_t chip;
    int32_t pad_;
    double speed;                   /* the kicker's speed, m/s, relative to the robot */
} sim_kick;

/* Everything one frame needs; pointers stay valid while the simulator lives. */
typedef struct {
    const mjModel *m;
    mjData *d;
    const sim_params *p;
    sim_ball *ball;
    const fw_params *fw_p;
    const fw_buffers *fw_b;
    uint8_t *ball_sensor;           /* the same array as fw_b->ball_sensor, writable */
    sim_kick *kicks;                /* room for max_kicks events */
    int32_t max_kicks;
    int32_t ball_geom;              /* the ball's collision geom id */
    const int32_t *geom_robot;      /* (ngeom,) robot index of each geom, -1: none */
    uint8_t *touched;               /* (n_robots,) the robot touched the ball this frame */
    int32_t *touch_order;           /* (n_robots,) robots in order of first touch */
    int32_t *n_touch;               /* (1,) entries of touch_order */
    int32_t *last_touch;            /* (1,) the robot of the frame's last touch, -1: none */
} sim_context;

size_t sim_params_size(void);
size_t sim_ball_size(void);
size_t sim_kick_size(void);
size_t sim_context_size(void);
size_t sim_fw_params_size(void);
size_t sim_fw_buffers_size(void);
int sim_header_version(void);

/*
 * One frame of c->p->steps physics steps. For each step k: fw_receive if k == deliver_step
 * (the command buffer was filled before the call; -1: no delivery), mj_step1, the
 * ball-robot contacts of d->contact recorded as touches, the ball sensor of every robot
 * (while some kicker is armed), fw_step, the kicks that hit the ball, the ball model's
 * pre-step, the dribblers, mj_step2. After the steps, the robots that kicked the ball
 * without a contact are appended to the touches (in kick order). last_touch is the robot of
 * the frame's last ball-robot contact, or the last such kicker.
 *
 * Returns the number of kick events written to c->kicks (at most c->max_kicks).
 */
int32_t sim_frame(const sim_context *c, int32_t deliver_step);

/*
 * Frames of n fields in one call (envs.core.Core): for each field i,
 * n_kicks[i] = sim_frame(ctx[i], deliver[i]), then fw_receive on its firmware where
 * post_receive[i] (the frame's commands arrived after its last step started, or none did:
 * the command buffer holds what arrived, or no valid command), then its qpos and qvel are
 * copied to qpos_out + i * nq and qvel_out + i * nv (all fields have the same nq and nv).
 */
void sim_frame_batch(const sim_context *const *ctx, int32_t n, const int32_t *deliver,
                     const uint8_t *post_receive, int32_t *n_kicks, double *qpos_out,
                     double *qvel_out);

#endif /* ENVS_FRAME_H */
