env_id: MCA-LimitCycle-v0
hyperparams:
  n_envs: 2
  n_timesteps: 1000000.0
  policy: MlpPolicy
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0001
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -0.5
args:
  env_id: MCA-LimitCycle-v0
  total_timesteps: '400000'
  seed: '0'
  n_envs: None
  subproc: 'True'
  hyperparams: /work/train_runs/ppo_lowlr.yml
  runs_dir: /work/train_runs/runs_lowlr
  eval_freq: '50000'
  eval_episodes: '50'
  checkpoint_freq: '50000'
  resume: None
  bc_steps: '20000'
  bc_epochs: '20'
  progress: 'False'
  device: cpu
n_envs: 2
total_timesteps: 400000
mca_gym: 0.1.0
behaviour_cloning:
  bc_transitions: 20000.0
  bc_final_loss: -1.731788194179535
