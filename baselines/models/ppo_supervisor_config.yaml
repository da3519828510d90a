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
    - 128
    - 128
args:
  env_id: MCA-LimitCycle-Supervisor-v0
  total_timesteps: None
  seed: '0'
  n_envs: None
  subproc: 'True'
  env_kwargs: '{"config": {"reward": {"switch": -0.5}}}'
  hyperparams: /work/main/train/hyperparams/ppo.yml
  runs_dir: /work/train_runs/sup_final
  eval_freq: '50000'
  eval_episodes: '100'
  checkpoint_freq: '50000'
  resume: None
  bc_steps: '150000'
  bc_epochs: '20'
  bc_noise: '0.1'
  bc_coef: '0.3'
  bc_fit_after_random: 'False'
  bc_switch_weight: '10.0'
  dagger_rounds: '0'
  critic_warmup_steps: '20000'
  progress: 'False'
  device: cpu
  torch_threads: '1'
n_envs: 2
total_timesteps: 200000
mca_gym: 0.1.0
warm_start:
- round: 0
  driver: expert
  transitions: 150000
  episodes: 836
  success_rate: 0.992822966507177
  fit_loss: 0.10863781496882438
warm_start_seconds: 109.58184885978699
