# PPO hyperparameters keyed by env id, in rl-baselines3-zoo's format (policy_kwargs as a mapping,
# so nothing is eval'd; lin_<x> decays linearly from x to 0). Used by `python -m train.ppo`; the zoo
# reads them too. The entries are the shipped models' (their model cards are in baselines/models/).
MCA-LimitCycle-v0: &flat
  n_envs: 2
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 2048
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [256, 256]
    log_std_init: -0.5

MCA-LimitCycle-Dense-v0:
  <<: *flat

# Supervisor task: no VecNormalize, the observation is already scaled to [-1, 1].
MCA-LimitCycle-Supervisor-v0: &supervisor
  n_envs: 2
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: false
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1e-4
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs:
    net_arch: [128, 128]

MCA-LimitCycle-Supervisor-Dense-v0:
  <<: *supervisor

# Recipes: each shipped model's whole training run, `python -m train.ppo --recipe NAME` (flags
# override single options). `options` are train.ppo's; `hyperparameters` the env id's entry above.

# The flat recipe shipped before 2026-12-15 (default generator only), trained with an older env.
ppo-default:
  options:
    env_id: MCA-LimitCycle-v0
    env_kwargs: {config: {reward: {time: -0.03}}}
    seed: 0
    vec_env: subproc
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: {steps: 150000, epochs: 20, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0}
  hyperparameters: *flat

# The same runs on a broader training distribution: per episode, the dense generator with
# probability 0.5, robot radius 0.1-0.35 m, obstacle radii x 0.7-1.3, square arenas of 8-11 m
# (the goal distance stays within the observation's 15 m), start-goal distance >= 4-7 m
# (docs/experiments/2026-12-15-broad-distribution.md).
ppo-broad:
  options:
    env_id: MCA-LimitCycle-v0
    env_kwargs: &broad_flat
      config:
        reward: {time: -0.03}
        randomization: &broad
          dense_probability: 0.5
          robot_radius: [0.1, 0.35]
          radius_factor: [0.7, 1.3]
          arena: [8.0, 11.0]
          start_goal_distance: [4.0, 7.0]
    seed: 0
    vec_env: batched
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: {steps: 150000, epochs: 20, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0}
  hyperparameters: *flat

# ppo-broad with the collision weight tripled (-30 instead of -10); not shipped
# (docs/experiments/2026-12-15-collision-penalty.md).
ppo-broad-collision30:
  options:
    env_id: MCA-LimitCycle-v0
    env_kwargs:
      config:
        reward: {time: -0.03, collision: -30.0}
        randomization: *broad
    seed: 0
    vec_env: batched
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: {steps: 150000, epochs: 20, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0}
  hyperparameters: *flat

# ppo-broad trained five times longer (1M PPO steps; the learning rate decays over them)
# (docs/experiments/2026-12-15-longer-training.md).
ppo-broad-long: &broad_long
  options: &broad_long_options
    env_id: MCA-LimitCycle-v0
    env_kwargs: *broad_flat
    seed: 0
    vec_env: batched
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: {steps: 150000, epochs: 20, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0}
  hyperparameters: &flat_1m
    <<: *flat
    n_timesteps: !!float 1e6

# ppo-broad trained fifteen times longer (3M PPO steps; the learning rate decays over them)
# (docs/experiments/2026-12-17-three-million-steps.md).
ppo-broad-3m:
  options: *broad_long_options
  hyperparameters:
    <<: *flat
    n_timesteps: !!float 3e6

# ppo-broad-long with a per-step proximity penalty: -0.1 x max(0, 1 - clearance / 0.2 m), the
# clearance being the gap from the robot's disc to the nearest obstacle surface
# (docs/experiments/2026-12-17-proximity-penalty.md).
ppo-broad-proximity:
  options:
    <<: *broad_long_options
    env_kwargs:
      config:
        reward: {time: -0.03, proximity: -0.1, proximity_distance: 0.2}
        randomization: *broad
  hyperparameters:
    <<: *flat
    n_timesteps: !!float 1e6

# ppo-broad-long with the dense generator in 80% of the training episodes instead of 50%
# (docs/experiments/2026-12-17-more-dense-maps.md).
ppo-broad-dense80:
  options:
    <<: *broad_long_options
    env_kwargs:
      config:
        reward: {time: -0.03}
        randomization:
          <<: *broad
          dense_probability: 0.8
  hyperparameters:
    <<: *flat
    n_timesteps: !!float 1e6

# ppo-broad-long with four times the warm start's demonstrations (600k expert transitions)
# (docs/experiments/2026-12-17-more-demonstrations.md).
ppo-broad-demos600k: &broad_demos
  options:
    <<: *broad_long_options
    warm_start: {steps: 600000, epochs: 20, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0}
  hyperparameters:
    <<: *flat
    n_timesteps: !!float 1e6

# ppo-broad-demos600k with four times the demonstrations again (2.4M), driven in 64 worlds of the
# batched core, and a quarter of the cloning epochs, so the warm start takes as many gradient steps
# (docs/experiments/2026-12-17-demonstrations-in-many-worlds.md).
ppo-broad-demos2400k: &broad_demos2400k
  options: &demos2400k_options
    <<: *broad_long_options
    warm_start: &demos2400k_warm {steps: 2400000, epochs: 5, noise: 0.25, critic_warmup_steps: 20000, coef: 1.0, num_envs: 64}
  hyperparameters: *flat_1m

# ppo-broad-demos2400k with each update's 4,096 steps gathered in 64 worlds of 64 steps instead of
# 2 of 2,048; --seed sets the seed (docs/experiments/2026-12-18-flat-64-worlds.md).
ppo-broad-demos2400k-64worlds:
  options: *demos2400k_options
  hyperparameters: &flat_1m_64worlds
    <<: *flat_1m
    n_envs: 64
    n_steps: 64

# ppo-broad-demos2400k-64worlds with the demonstrations driven and labelled by gLC* on each world's
# known map (warm_start.teacher: glc) instead of the MCA expert; --seed sets the seed
# (docs/experiments/2026-12-24-glc-teacher.md).
ppo-broad-glc-teacher:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: glc}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-teacher with gLC* planning at the expert's safety margin (0.2 m instead of 0.14 m;
# teacher: glc-expert-margin), its demonstrations driven in 2 processes; --seed sets the seed
# (docs/experiments/2026-12-24-glc-teacher-expert-margin.md).
ppo-broad-glc-margin:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: glc-expert-margin, processes: 2}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-margin with one DAgger round after the cloning (the clone drives 2.4M steps, gLC*
# labels them, the actor is refitted on all 4.8M pairs); --seed sets the seed
# (docs/experiments/2026-12-24-glc-teacher-dagger.md).
ppo-broad-glc-dagger:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: glc-expert-margin, processes: 2, dagger_rounds: 1}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-margin with every obstacle of the map in the observation: 12 slots (the most either
# generator draws) filled within 16 m (beyond an 11 m arena's diagonal), so 86 floats instead of 58;
# the lidar is unchanged; --seed sets the seed (docs/experiments/2026-12-24-glc-teacher-whole-map.md).
ppo-broad-glc-map:
  options:
    <<: *demos2400k_options
    env_kwargs:
      config:
        reward: {time: -0.03}
        randomization: *broad
        sensor: {n_obstacles: 12, obstacle_range: 16.0}
    warm_start: {<<: *demos2400k_warm, teacher: glc-expert-margin, processes: 2}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-margin taught by gLC* planning round every pair of obstacles whose surfaces are less
# than 2 (R_R + M_s) + 0.4 m apart (teacher: glc-closed-gaps); --seed sets the seed
# (docs/experiments/2026-12-24-glc-teacher-closed-gaps.md).
ppo-broad-glc-gaps:
  options: &glc_gaps_options
    <<: *demos2400k_options
    warm_start: &glc_gaps_warm {<<: *demos2400k_warm, teacher: glc-closed-gaps, processes: 2}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-gaps with the cloning term during PPO weighted 0.3 instead of 1.0; --seed sets the
# seed (docs/experiments/2026-12-24-glc-teacher-cloning-weight.md).
ppo-broad-glc-gaps-coef03:
  options:
    <<: *glc_gaps_options
    warm_start: {<<: *glc_gaps_warm, coef: 0.3}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-gaps trained twice as long (2M PPO steps; the learning rate decays over them);
# --seed sets the seed (docs/experiments/2026-12-24-glc-teacher-two-million-steps.md).
ppo-broad-glc-gaps-2m:
  options: *glc_gaps_options
  hyperparameters:
    <<: *flat_1m_64worlds
    n_timesteps: !!float 2e6

# ppo-broad-glc-gaps with each obstacle slot's surface gap to its nearest neighbour in the
# observation (sensor.gap_range 2 m: 5 more floats, 63 in all); --seed sets the seed
# (docs/experiments/2026-12-24-glc-teacher-seen-gaps.md).
ppo-broad-glc-gaps-seen:
  options:
    <<: *glc_gaps_options
    env_kwargs:
      config:
        reward: {time: -0.03}
        randomization: *broad
        sensor: {gap_range: 2.0}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-glc-gaps-seen with the reward term narrow_gap -0.2: per step, times how far the robot is
# into a gap narrower than 2 R_R + 0.8 m between two obstacles (within a detour of 0.5 m), the gaps
# the teacher goes round; --seed sets the seed (docs/experiments/2026-12-25-glc-teacher-narrow-gap-cost.md).
ppo-broad-glc-gaps-narrow:
  options:
    <<: *glc_gaps_options
    env_kwargs:
      config:
        reward: {time: -0.03, narrow_gap: -0.2}
        randomization: *broad
        sensor: {gap_range: 2.0}
  hyperparameters: *flat_1m_64worlds

# ppo-broad-demos2400k (the shipped flat recipe) on wider size ranges: robot radius 0.1-0.45 m
# instead of 0.1-0.35 m and obstacle radii x 0.7-1.6 instead of x 0.7-1.3; --seed sets the seed
# (docs/experiments/2026-12-25-wider-sizes.md).
ppo-broad-sizes:
  options:
    <<: *demos2400k_options
    env_kwargs:
      config:
        reward: {time: -0.03}
        randomization:
          <<: *broad
          robot_radius: [0.1, 0.45]
          radius_factor: [0.7, 1.6]
  hyperparameters: *flat_1m

# ppo-broad-demos2400k (the flat recipe shipped until 2026-12-25) taught by the expert with a 0.15 m safety margin
# instead of 0.2 m (warm_start.teacher: expert-margin:0.15); --seed sets the seed
# (docs/experiments/2026-12-25-close-margin-teacher.md).
ppo-broad-close-teacher:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: 'expert-margin:0.15'}
  hyperparameters: *flat_1m

# ppo-broad-close-teacher with the teacher's safety margin 0.175 m (warm_start.teacher:
# expert-margin:0.175); --seed sets the seed (docs/experiments/2026-12-25-close-margin-teacher.md).
ppo-broad-close-teacher-175:
  options: &close175_options
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: 'expert-margin:0.175'}
  hyperparameters: *flat_1m

# ppo-broad-close-teacher-175 (the shipped flat recipe) taught by the same expert without rule 8's flip
# after 10 s without progress (warm_start.teacher: expert-no-stuck-flip-margin:0.175); --seed sets
# the seed (docs/experiments/2026-12-25-no-stuck-flip-teacher.md).
ppo-broad-no-flip-teacher:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: 'expert-no-stuck-flip-margin:0.175'}
  hyperparameters: *flat_1m

# ppo-broad-close-teacher-175 (the shipped flat recipe) taught by its teacher with an influence
# radius R_I = R_c + 0.4 m instead of + 0.3 m (warm_start.teacher:
# expert-wide-influence-margin:0.175); --seed sets the seed
# (docs/experiments/2026-12-25-wide-influence-teacher.md).
ppo-broad-wide-influence-teacher:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, teacher: 'expert-wide-influence-margin:0.175'}
  hyperparameters: *flat_1m

# ppo-broad-demos2400k with a time penalty of -0.05 per step instead of -0.03; --seed sets the seed
# (docs/experiments/2026-12-17-time-penalty.md).
ppo-broad-time05:
  options:
    <<: *demos2400k_options
    env_kwargs:
      config:
        reward: {time: -0.05}
        randomization: *broad
  hyperparameters: *flat_1m

# ppo-broad-demos2400k with a discount of 0.995 instead of 0.99; --seed sets the seed
# (docs/experiments/2026-12-17-discount-995.md).
ppo-broad-gamma995:
  options: *demos2400k_options
  hyperparameters:
    <<: *flat_1m
    gamma: 0.995

# ppo-broad-demos2400k with the cloning term during PPO weighted 0.3 instead of 1.0; --seed sets
# the seed (docs/experiments/2026-12-17-flat-cloning-weight.md).
ppo-broad-coef03:
  options:
    <<: *demos2400k_options
    warm_start: {<<: *demos2400k_warm, coef: 0.3}
  hyperparameters: *flat_1m

# ppo-broad-demos2400k with actor and critic of two hidden layers of 512 instead of 256; --seed sets
# the seed (docs/experiments/2026-12-17-clone-fit-length.md, stage 2).
ppo-broad-net512:
  options: *demos2400k_options
  hyperparameters:
    <<: *flat_1m
    policy_kwargs:
      net_arch: [512, 512]
      log_std_init: -0.5

# The shipped flat model: ppo-broad-close-teacher-175 with seed 0, confirmed and checked on unused
# episodes by the rule of docs/experiments/2026-12-25-radius-margin.md (round 3). The models shipped
# before it: the same recipe with seed 1 (2026-12-25), ppo-broad-demos2400k with seed 0
# (2026-12-17 to 2026-12-25).
ppo:
  options:
    <<: *close175_options
    seed: 0
  hyperparameters: *flat_1m

# The supervisor on the broad distribution (docs/experiments/2026-12-15-broad-distribution.md);
# shipped, with seed 2, until 2026-12-17.
ppo-supervisor-broad: &supervisor_broad
  options: &supervisor_broad_options
    env_id: MCA-LimitCycle-Supervisor-v0
    env_kwargs:
      config:
        reward: {switch: -0.5}
        randomization: *broad
    seed: 2
    vec_env: batched
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: &supervisor_warm
      steps: 400000
      epochs: 20
      noise: 0.1
      lag: 0.5
      fit_after_random: false
      switch_weight: 10.0
      critic_warmup_steps: 20000
      coef: 0.3
  hyperparameters: *supervisor

# ppo-supervisor-broad trained five times longer (1M PPO steps); --seed sets the seed
# (docs/experiments/2026-12-15-longer-training.md).
ppo-supervisor-broad-long:
  options: *supervisor_broad_options
  hyperparameters:
    <<: *supervisor
    n_timesteps: !!float 1e6

# ppo-supervisor-broad with four times the warm start's demonstrations (1.6M transitions); --seed
# sets the seed (docs/experiments/2026-12-17-supervisor-more-demonstrations.md).
ppo-supervisor-demos1600k:
  options:
    <<: *supervisor_broad_options
    warm_start: {<<: *supervisor_warm, steps: 1600000}
  hyperparameters: *supervisor

# ppo-supervisor-broad with the cloning term during PPO weighted 1.0 instead of 0.3, as the flat
# recipe's; --seed sets the seed (docs/experiments/2026-12-17-supervisor-cloning-weight.md).
ppo-supervisor-coef1:
  options:
    <<: *supervisor_broad_options
    warm_start: {<<: *supervisor_warm, coef: 1.0}
  hyperparameters: *supervisor

# ppo-supervisor-broad with a network of two 256-unit layers instead of 128; --seed sets the seed
# (docs/experiments/2026-12-17-supervisor-wider-network.md).
ppo-supervisor-net256:
  options: *supervisor_broad_options
  hyperparameters:
    <<: *supervisor
    policy_kwargs:
      net_arch: [256, 256]

# ppo-supervisor-broad with both changes that were better by their rules: the [256, 256] network
# and the cloning term of 1.0; --seed sets the seed
# (docs/experiments/2026-12-17-supervisor-wider-network-and-cloning.md).
ppo-supervisor-net256-coef1:
  options: &supervisor_net256_coef1_options
    <<: *supervisor_broad_options
    warm_start: {<<: *supervisor_warm, coef: 1.0}
  hyperparameters: &supervisor_net256_coef1_hp
    <<: *supervisor
    policy_kwargs:
      net_arch: [256, 256]

# ppo-supervisor-net256-coef1 with lags of 0.8 in its demonstrations (mean 4 steps instead of 1);
# --seed sets the seed (docs/experiments/2026-12-17-supervisor-longer-lags.md).
ppo-supervisor-lag08:
  options: &supervisor_lag08_options
    <<: *supervisor_net256_coef1_options
    warm_start: &supervisor_lag08_warm {<<: *supervisor_warm, coef: 1.0, lag: 0.8}
  hyperparameters: *supervisor_net256_coef1_hp

# ppo-supervisor-lag08 (the shipped supervisor's recipe) taught by the expert without rule 8's flip
# after 10 s without progress (warm_start.teacher: expert-no-stuck-flip); --seed sets the seed
# (docs/experiments/2026-12-25-no-stuck-flip-supervisor.md).
ppo-supervisor-no-flip-teacher:
  options:
    <<: *supervisor_lag08_options
    warm_start: {<<: *supervisor_lag08_warm, teacher: expert-no-stuck-flip}
  hyperparameters: *supervisor_net256_coef1_hp

# ppo-supervisor-lag08 taught by the expert tuned for fewer switches (warm_start.teacher:
# expert-steady: no stuck flip, exit hysteresis 0.2 m, lookahead 0.15 m); --seed sets the seed
# (docs/experiments/2026-12-25-steady-teacher-supervisor.md).
ppo-supervisor-steady-teacher:
  options:
    <<: *supervisor_lag08_options
    warm_start: {<<: *supervisor_lag08_warm, teacher: expert-steady}
  hyperparameters: *supervisor_net256_coef1_hp

# The shipped supervisor: ppo-supervisor-lag08 with seed 1, the best of its three seeds on the
# held-apart episodes, then better than the supervisor shipped before it on 2,000 unused episodes
# (docs/experiments/2026-12-17-supervisor-longer-lags.md).
ppo-supervisor:
  options:
    <<: *supervisor_lag08_options
    seed: 1
  hyperparameters: *supervisor_net256_coef1_hp

# The supervisor shipped from 2026-12-17 until the longer lags: ppo-supervisor-net256-coef1 with
# seed 2, chosen among thirteen supervisors on 2,000 unused episodes by the rule of
# docs/experiments/2026-12-17-supervisor-selection-on-a-larger-set.md.
ppo-supervisor-net256-coef1-seed2:
  options:
    <<: *supervisor_net256_coef1_options
    seed: 2
  hyperparameters: *supervisor_net256_coef1_hp

# The supervisor recipe shipped before 2026-12-15 (default generator only), trained with an older env.
ppo-supervisor-default:
  options:
    env_id: MCA-LimitCycle-Supervisor-v0
    env_kwargs: {config: {reward: {switch: -0.5}}}
    seed: 0
    vec_env: subproc
    eval_freq: 50000
    eval_episodes: 100
    checkpoint_freq: 50000
    warm_start: *supervisor_warm
  hyperparameters: *supervisor
