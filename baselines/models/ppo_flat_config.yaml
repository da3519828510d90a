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
  runs_dir: /tmp/s42/c175/runs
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
    processes: 1
    teacher: expert-margin:0.175
  recipe: ppo-broad-close-teacher-175
  progress: false
  device: cpu
  torch_threads: null
  critic_thread: true
n_envs: 2
total_timesteps: 1000000
mca_gym: 0.1.0
environment:
  python: 3.11.7
  packages:
    torch: 2.13.0+cpu
    numpy: 2.4.6
    numba: 0.68.1
    llvmlite: 0.50.0
    stable-baselines3: 2.9.2
    gymnasium: 1.4.0
    pymunk: 7.4.0
  cpu: AMD EPYC
  torch_cpu_capability: AVX512
  numpy_cpu_features:
  - AVX
  - AVX2
  - AVX512BF16
  - AVX512BITALG
  - AVX512BW
  - AVX512CD
  - AVX512DQ
  - AVX512F
  - AVX512IFMA
  - AVX512VBMI
  - AVX512VBMI2
  - AVX512VL
  - AVX512VNNI
  - AVX512VPOPCNTDQ
  - AVX512_CLX
  - AVX512_CNL
  - AVX512_ICL
  - AVX512_SKX
  - FMA3
warm_start:
- round: 0
  driver: expert-margin:0.175
  transitions: 2400000
  episodes: 12618
  success_rate: 0.9789982564590268
  fit_loss: -1.2218630909919739
warm_start_seconds: 206.7335696220398
