env_id: MCA-LimitCycle-v0
hyperparams:
  n_envs: 2
  n_timesteps: 1000000.0
  policy: MlpPolicy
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
    net_arch:
    - 256
    - 256
    log_std_init: -0.5
args:
  env_id: MCA-LimitCycle-v0
  total_timesteps: null
  seed: 0
  n_envs: null
  vec_env: batched
  env_kwargs: '{"config": {"reward": {"time": -0.03}, "randomization": {"dense_probability":
    0.5, "robot_radius": [0.1, 0.35], "radius_factor": [0.7, 1.3], "arena": [8.0,
    11.0], "start_goal_distance": [4.0, 7.0]}}}'
  hyperparams: /work/main/train/hyperparams/ppo.yml
  runs_dir: /work/d2400/runs
  eval_freq: 50000
  eval_episodes: 100
  checkpoint_freq: 50000
  resume: null
  warm_start:
    steps: 2400000
    epochs: 5
    noise: 0.25
    dagger_rounds: 0
    critic_warmup_steps: 20000
    coef: 1.0
    fit_after_random: true
    switch_weight: 1.0
    lag: 0.0
    num_envs: 64
  recipe: ppo-broad-demos2400k
  progress: true
  device: cpu
  torch_threads: 1
n_envs: 2
total_timesteps: 1000000
mca_gym: 0.1.0
warm_start:
- round: 0
  driver: expert
  transitions: 2400000
  episodes: 12498
  success_rate: 0.9763962233957433
  fit_loss: -0.9760684847831727
warm_start_seconds: 332.02230739593506
