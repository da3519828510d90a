env_id: MCA-LimitCycle-v0
hyperparams:
  n_envs: 2
  n_timesteps: 200000.0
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
  total_timesteps: None
  seed: '0'
  n_envs: None
  subproc: 'True'
  env_kwargs: '{"config": {"reward": {"time": -0.03}}}'
  hyperparams: /work/main/train/hyperparams/ppo.yml
  runs_dir: /work/train_runs/flat_bc1.0
  eval_freq: '50000'
  eval_episodes: '100'
  checkpoint_freq: '50000'
  resume: None
  bc_steps: '150000'
  bc_epochs: '20'
  bc_noise: '0.25'
  bc_coef: '1.0'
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
  episodes: 818
  success_rate: 0.9975550122249389
  fit_loss: -1.757172656059265
warm_start_seconds: 105.71034073829651
