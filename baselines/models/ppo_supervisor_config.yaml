env_id: MCA-LimitCycle-Supervisor-v0
hyperparams:
  n_envs: 2
  n_timesteps: 600000.0
  policy: MlpPolicy
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs:
    net_arch:
    - 128
    - 128
args:
  env_id: MCA-LimitCycle-Supervisor-v0
  total_timesteps: '300000'
  seed: '0'
  n_envs: None
  subproc: 'True'
  env_kwargs: '{"config": {"reward": {"switch": -0.25}}}'
  hyperparams: /work/train_runs/ppo_supA.yml
  runs_dir: /work/train_runs/runs_supA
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
total_timesteps: 300000
mca_gym: 0.1.0
warm_start:
- round: 0
  driver: expert
  transitions: 60000
  episodes: 286
  success_rate: 0.9790209790209791
  fit_loss: 0.04097785893827677
warm_start_seconds: 341.04289865493774
