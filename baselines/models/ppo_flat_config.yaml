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
  total_timesteps: None
  seed: '0'
  n_envs: None
  subproc: 'True'
  env_kwargs: '{}'
  hyperparams: /work/train_runs/ppo_long.yml
  runs_dir: /work/train_runs/runs_long
  eval_freq: '50000'
  eval_episodes: '100'
  checkpoint_freq: '50000'
  resume: None
  bc_steps: '60000'
  bc_epochs: '20'
  dagger_rounds: '0'
  critic_warmup_steps: '20000'
  progress: 'False'
  device: cpu
n_envs: 2
total_timesteps: 1000000
mca_gym: 0.1.0
warm_start:
- round: 0
  driver: expert
  transitions: 60000
  episodes: 347
  success_rate: 0.9942363112391931
  fit_loss: -2.134993839263916
warm_start_seconds: 223.94349336624146
