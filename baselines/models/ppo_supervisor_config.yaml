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
  hyperparams: /work/snap4/train/hyperparams/ppo.yml
  runs_dir: /work/train_runs/sup_lagw1_0.5
  eval_freq: '50000'
  eval_episodes: '100'
  checkpoint_freq: '50000'
  resume: None
  bc_steps: '400000'
  bc_epochs: '20'
  bc_noise: '0.1'
  bc_coef: '0.3'
  bc_fit_after_random: 'False'
  bc_switch_weight: '10.0'
  bc_lag: '0.5'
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
  transitions: 400000
  episodes: 2219
  success_rate: 0.9887336638125281
  fit_loss: 0.08572708256542683
warm_start_seconds: 253.40622329711914
