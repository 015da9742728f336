# TQC (sb3-contrib) hyperparameters in rl-baselines3-zoo format (see ppo.yml): SAC with a
# distributional critic (truncated quantiles), as the zoo trains it.
# v2: the designer is told the speed only (what air data gives before the encounter)
nes_env/AirfoilNESDesign-v2: &design
  n_envs: 4
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.0
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  env_kwargs:
    nes_mass_ratio: 0.05   # the reference design: the optimized passive NES
    nes_location: 1.6846953040188868
    nes_stiffness: 69365.93093530522
    nes_damping: 0.9011520674942305
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]
# v1 (gust preview: also told the coming gust), the same hyperparameters
nes_env/AirfoilNESDesign-v1: *design

nes_env/AirfoilNES-v1:
  n_envs: 16
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: [64, 64]}
  env_kwargs:
    nes_mass_ratio: 0.05
    nes_location: 1.6846953040188868
    nes_stiffness: 69365.93093530522
    nes_damping: 0.9011520674942305
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]

train.py:
  nes_env/AirfoilNESDesign-v2:
    eval_freq: 5000
    checkpoint_freq: 10000
    quick:
      n_timesteps: 600
      learning_starts: 200
      batch_size: 64
      eval_freq: 300
      checkpoint_freq: 300
    variants:
      preview:         # told the coming gust's peak and gradient too (gust preview, as v1)
        env_kwargs: {condition_observed: [speed, gust]}
  nes_env/AirfoilNESDesign-v1:
    eval_freq: 5000
    checkpoint_freq: 10000
    quick:
      n_timesteps: 600
      learning_starts: 200
      batch_size: 64
      eval_freq: 300
      checkpoint_freq: 300
  nes_env/AirfoilNES-v1:
    eval_freq: 50000
    checkpoint_freq: 100000
    quick:
      n_envs: 4
      n_timesteps: 2000
      learning_starts: 500
      batch_size: 64
      eval_freq: 1000
      checkpoint_freq: 1000
    variants:
      utd1:            # one gradient step per env step (16 a step of the 16 envs), as
        gradient_steps: 16   # sac.yml's utd1, instead of one per step of all 16
