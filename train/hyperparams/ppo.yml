# PPO hyperparameters keyed by env id, in rl-baselines3-zoo's format (policy_kwargs as a mapping,
# so nothing is eval'd; lin_<x> decays linearly from x to 0). Used by `python -m train.ppo`; the zoo
# can read them too. See baselines/models/TRAINING.md for what was tried and measured.
# Flat task: lr 1e-4 and 5 epochs, because with 3e-4 and 10 epochs PPO eroded the behaviour-cloned
# policy (held-apart success 92% -> 46-62%); n_steps 2048 per env for less noisy advantages.
# 2e5 steps: started from a DART clone, held-apart success is 95-98% from 50k on and no better
# after 200k (a 400k run: 96, 93, 98, 98, 95, 96, 95, 93%).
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

# Supervisor task: lin_1e-4 and 5 epochs keep the DART clone's 99-100% held-apart success for
# 150k steps; lin_3e-4 and 10 epochs eroded it to 94-97% (TRAINING.md). No VecNormalize: the
# observation is already scaled to [-1, 1], and with the same warm start and seed the run without
# it succeeded in 99.5-100% of held-apart episodes against 98-98.5% with it (TRAINING.md).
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
