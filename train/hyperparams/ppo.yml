# PPO per env, rl-baselines3-zoo layout (keys: train/config.py). Residual mode: the
# classical skill is the prior, the policy learns a correction scaled per channel
# (vx, vy, omega, kick, chip, dribble); a kick scale of 2 lets the residual fire.
RoboDragons/CirclePass-v0:
  # tuned on prototype runs (lead, session 4): 128-step rollouts, 5 epochs at 2e-4 with a
  # KL stop (64 steps at 3e-4 learnt the faster arc in minutes, then oscillated). The time
  # weight (-0.1 per frame until the kick, default -0.01) makes a frame saved worth about a
  # 0.02 rad pass error: at -0.05 the residual reached 0.87-0.88x the classical time with
  # a pass error of 0.010 rad against 0.026, too close to the 0.9x target.
  n_envs: 64
  # 10 evaluations, about 12 minutes on one core beside another run (target: <= 30 min)
  n_timesteps: 1310720
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  learning_rate: 2.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
  seed: 0
  env_kwargs: {reward_time_weight: -0.1}
  prior: circle_pass
  # vx, vy, omega, kick, chip, dribble. The prior's kick channel is -1 when it does not
  # kick and power/255 when it does: a kick scale of 1 could only disarm the prior's kick
  # (the first runs learnt to stall so), 2 lets the residual fire (a > 0.5), disarm or set
  # the power. The pass is a straight kick and the kicker does not dribble.
  residual_scale: [0.3, 0.3, 0.3, 2.0, 0.0, 0.0]
  log_std_init: -2.5
  eval_freq: 131072
  eval_episodes: 64
  eval_seed: 1000000
  eval_env_kwargs: {}
  domain_randomization: typical
  checkpoint_freq: 524288
  threads: 1
  rllib:  # dragons train --engine rllib: as the throw-in's
    target_kl: null
    normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}

RoboDragons/DynamicKick-v0:
  # as CirclePass-v0's; trained over the kick table's angles and its faster balls (the
  # default start range stops at 2 m/s and 30 degrees, where the classical kick rarely
  # misses; a 0.5-3 m/s run spent most episodes where there is nothing to gain)
  n_envs: 64
  n_timesteps: 2621440
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  learning_rate: 2.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
  seed: 0
  env_kwargs: {ball_speed: [1.0, 3.0], ball_angle_deg: [-60.0, 60.0]}
  prior: dynamic_kick
  # vx, vy, omega, kick, chip, dribble: kick scale 2 as for CirclePass-v0 (fire, disarm,
  # power); the kick is straight and the skill does not dribble
  residual_scale: [0.3, 0.3, 0.3, 2.0, 0.0, 0.0]
  # the classical kick's misses are balls it reaches but never arms for (traces, session
  # 5): at sigma 0.08 the kick channel (prior -1, fires above 0 -> a > 0.5) never explored
  # arming; sigma 0.37 there arms about one step in eleven, the motion keeps 0.08
  log_std_init: [-2.5, -2.5, -2.5, -1.0, -2.5, -2.5]
  eval_freq: 131072
  eval_episodes: 64
  eval_seed: 1000000
  eval_env_kwargs: {}
  domain_randomization: typical
  checkpoint_freq: 524288
  threads: 1
  rllib:  # dragons train --engine rllib: as the throw-in's
    target_kl: null
    normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}

ssl_soccer_v0-throw_in:
  # parameter sharing (train/soccer_vec.py): n_envs counts FIELDS; each gives 3 sub-envs
  # (learners blue_0 kicker, blue_1 intended receiver, blue_2), so 32 fields x 64 steps
  # = 6144 samples a rollout. Prior: the kicker plays circle_pass, the receivers their
  # scripted Receiver; the yellow defenders stay scripted interceptors. Measured 3.4k
  # steps/s inside learn (one core, the other loaded): 3.1M steps ~ 16 min + 32 evals.
  n_envs: 32
  n_timesteps: 3145728
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  learning_rate: 2.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
  seed: 0
  # time -0.1 per robot and frame (default -0.001): with the default the residual learnt
  # to hold the ball (pass completion 27 % -> 2-8 % over 1M steps, time to the pass 1.4 ->
  # 4.5 s of the 5 s horizon): a classical pass is intercepted 3 times in 4, so +10 for a
  # pass and -5 for a turnover make passing worth less than holding, and the horizon is a
  # truncation that bootstraps. -0.1 makes holding cost about 10 in value, a pass about 7.
  env_kwargs: {reward_time_weight: -0.1}
  prior: circle_pass
  # vx, vy, omega, kick, chip, dribble: kick scale 2 as for CirclePass-v0 (fire, disarm,
  # power), no chip, the receivers' dribbler is theirs to tune
  residual_scale: [0.3, 0.3, 0.3, 2.0, 0.0, 0.5]
  log_std_init: -2.5
  eval_freq: 98304
  eval_episodes: 64
  eval_seed: 1000000
  eval_env_kwargs: {}
  domain_randomization: typical
  checkpoint_freq: 491520
  threads: 1
  # dragons train --engine rllib (train/rllib_trainer.py): RLlib has no early stop of the
  # epochs on KL (target_kl) and no return normalisation; the rest maps onto PPOConfig
  rllib:
    target_kl: null
    normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
