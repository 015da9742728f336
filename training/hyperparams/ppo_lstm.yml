# RecurrentPPO (sb3-contrib; the zoo's algo name ppo_lstm) in rl-baselines3-zoo format:
#   python -m rl_zoo3.train --algo ppo_lstm --env nes_env/AirfoilNES-v1 --gym-packages nes_env \
#       -conf training/hyperparams/ppo_lstm.yml
# and train.py (--algo ppo_lstm) reads the same entry. An LSTM of 64 units in front of the
# actor and one in front of the critic: memory for control from the sensors, where a
# memoryless policy of accelerations cannot recover the phase of the motion. The entry is
# the default task (the same env_kwargs as ppo.yml's); the variant sensors flies the edge
# accelerometers and the NES transducer instead of the state;
# PPO's settings otherwise (training/hyperparams/ppo.yml), but 1M steps, 4 epochs of
# two minibatches per update: an LSTM trains ~6x slower than the MLP per step on 2 cores,
# and so it fits 15 minutes (benchmarks/bench_training.py).
nes_env/AirfoilNES-v1:
  n_envs: 32
  n_timesteps: !!float 1e6
  policy: MlpLstmPolicy
  n_steps: 128
  batch_size: 2048
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  normalize: {norm_obs: false, norm_reward: true}
  policy_kwargs: {net_arch: {pi: [64], vf: [64]}, lstm_hidden_size: 64,
                  enable_critic_lstm: true, log_std_init: -1.0}
  env_kwargs:
    nes_mass_ratio: 0.05
    nes_location: 1.6846953040188868
    nes_stiffness: 69365.93093530522
    nes_damping: 0.9011520674942305
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]

train.py:
  nes_env/AirfoilNES-v1:
    eval_freq: 500000
    checkpoint_freq: 1000000
    quick:
      n_envs: 8
      n_timesteps: 4096
      n_steps: 128
      batch_size: 256
      n_epochs: 2
      eval_freq: 2048
      checkpoint_freq: 2048
    variants:
      sensors:         # the sensors alone (edge accelerometers, the device's transducer)
        env_kwargs: {observation: sensors}
      noisy:           # the sensors with noise 0.01 and one step of delay
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1}
      robust:          # out of the lab: sensors, their noise, a step of delay, spread wings
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1,
                     wing_uncertainty: 0.1}
