# PPO hyperparameters, keyed by env id (rl-baselines3-zoo style). `quick` overrides the entry
# for `train.py --quick`. env_kwargs.nes_from takes the NES mass ratio, location and initial
# stiffness/damping from a named passive configuration.
nes_env/AirfoilNES-v1:
  n_envs: 32
  n_timesteps: !!float 6e6
  policy: MlpPolicy
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, log_std_init: -1.0}
  env_kwargs:
    nes_from: optimized-passive
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]
  eval_freq: 500000
  checkpoint_freq: 1000000
  quick:
    n_envs: 8
    n_timesteps: 16384
    n_steps: 256
    batch_size: 512
    n_epochs: 2
    eval_freq: 8192
    checkpoint_freq: 8192

nes_env/AirfoilNESDesign-v0:
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.0
  learning_rate: !!float 3e-4
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  env_kwargs:
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]
  eval_freq: 5000
  checkpoint_freq: 10000
  quick:
    n_timesteps: 1024
    n_steps: 128
    batch_size: 128
    n_epochs: 2
    eval_freq: 512
    checkpoint_freq: 512
