env_id: MCA-LimitCycle-Supervisor-v0
hyperparams:
  n_envs: 2
  n_timesteps: 200000.0
  policy: MlpPolicy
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
    net_arch:
    - 256
    - 256
args:
  env_id: MCA-LimitCycle-Supervisor-v0
  total_timesteps: null
  seed: 1
  n_envs: null
  vec_env: batched
  env_kwargs: '{"config": {"reward": {"switch": -0.5}, "randomization": {"dense_probability":
    0.5, "robot_radius": [0.1, 0.35], "radius_factor": [0.7, 1.3], "arena": [8.0,
    11.0], "start_goal_distance": [4.0, 7.0]}}}'
  hyperparams: /work/main/train/hyperparams/ppo.yml
  runs_dir: /work/slag2/runs
  eval_freq: 50000
  eval_episodes: 100
  checkpoint_freq: 50000
  resume: null
  warm_start:
    steps: 400000
    epochs: 20
    noise: 0.1
    dagger_rounds: 0
    critic_warmup_steps: 20000
    coef: 1.0
    fit_after_random: false
    switch_weight: 10.0
    lag: 0.8
    num_envs: 1
  recipe: ppo-supervisor-lag08
  progress: false
  device: cpu
  torch_threads: 1
n_envs: 2
total_timesteps: 200000
mca_gym: 0.1.0
warm_start:
- round: 0
  driver: expert
  transitions: 400000
  episodes: 2337
  success_rate: 0.8155755241762944
  fit_loss: 0.1231303095817566
warm_start_seconds: 281.3097665309906
