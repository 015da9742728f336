# PPO hyperparameters in rl-baselines3-zoo format: every env-id entry loads in the zoo as it is,
#   python -m rl_zoo3.train --algo ppo --env nes_env/AirfoilNES-v1 --gym-packages nes_env \
#       -conf training/hyperparams/ppo.yml
# and train.py reads the same entries; its own options are under `train.py:` (the zoo ignores
# that key). env_kwargs place the NES where the best passive design has it (optimized-passive:
# 5 %, trailing edge, its k_n2 and C_y2 as the initial settings; a test keeps them equal to
# baselines/configs/optimized-passive.json), so the agent is compared with the best fixed
# setting at the same placement.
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
  env_kwargs: &placement
    nes_mass_ratio: 0.05
    nes_location: 1.6846953040188868
    nes_stiffness: 69365.93093530522
    nes_damping: 0.9011520674942305
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]

# v2: the designer is told the speed only (what air data gives before the encounter)
nes_env/AirfoilNESDesign-v2: &design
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
    nes_mass_ratio: 0.05   # the reference design: the optimized passive NES
    nes_location: 1.6846953040188868
    nes_stiffness: 69365.93093530522
    nes_damping: 0.9011520674942305
    speed_range: [17.0, 19.5]
    gust_amplitude_range: [0.5, 4.5]
    gust_length_range: [1.0, 2.5]
# v1 (gust preview: also told the coming gust), the same hyperparameters
nes_env/AirfoilNESDesign-v1: *design

train.py:
  nes_env/AirfoilNES-v1:
    # what `python train.py` trains: the best recipe measured (docs/results.md) that fits
    # the default run's 15 minutes on 2 cores (the previous default's rounds, labels and
    # annealed fits, its teacher predicting in 2 ms RK4 steps: the exact teacher's run took
    # 18.6 minutes; README for its time); the entry above as it is,
    # PPO from scratch (what the zoo trains): `--variant none`
    default_variant: mpc-imitation-long-pitch30-cosine-rk5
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
    variants:
      damping-only:    # only C_y2 is retuned: the device needs no power at all
        env_kwargs: {tunable: [damping]}
      ideal:           # any change, its work supplied for free (active-equivalent bound)
        env_kwargs: {actuation: ideal}
      robust:          # out of the lab: sensors, their noise, a step of delay, spread wings
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1,
                     wing_uncertainty: 0.1}
      sensors:         # the sensors alone (edge accelerometers, the device's transducer)
        env_kwargs: {observation: sensors}
      sensors-memory:  # the sensors, the agent told its last 8 observations (80 ms), 2M steps
        frame_stack: 8
        n_timesteps: !!float 2e6
        env_kwargs: {observation: sensors}
      noisy-memory:    # the same with sensor noise 0.01 and one step of delay
        frame_stack: 8
        n_timesteps: !!float 2e6
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1}
      sensors-asymmetric:  # sensors-memory, its critic told the exact state in training
        frame_stack: 8
        privileged_critic: true
        n_timesteps: !!float 2e6
        env_kwargs: {observation: sensors}
      robust-memory:   # robust (sensors, noise, delay, spread wings) with that memory
        frame_stack: 8
        n_timesteps: !!float 2e6
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1,
                     wing_uncertainty: 0.1}
      mpc-imitation:   # taught by the MPC first: behaviour cloning, 2 DAgger rounds; no PPO
        imitation: &taught {rounds: 3, envs: 32, steps: 1000}
        n_timesteps: 0
      sensors-memory-imitation: &sensor-taught  # the sensors, the stack of 8, as mpc-imitation
        frame_stack: 8
        imitation: *taught
        n_timesteps: 0
        env_kwargs: {observation: sensors}
      noisy-memory-imitation:    # the same with sensor noise 0.01 and one step of delay
        <<: *sensor-taught
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1}
      robust-memory-imitation:   # and the wings spread by ±10 % (the robust variant's env)
        <<: *sensor-taught
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1,
                     wing_uncertainty: 0.1}
      mpc-imitation-ppo:  # mpc-imitation, then 1M steps of PPO from the taught actor (worse)
        imitation: *taught
        n_timesteps: !!float 1e6
        learning_rate: !!float 1e-4
        policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, log_std_init: -2.5}
      mpc-imitation-samples256:  # mpc-imitation, its teacher planning with 256 candidate
        # sequences instead of 128 (a less noisy, better MPC: the teacher's quality alone)
        imitation: {<<: *taught, teacher_kwargs: {samples: 256}}
        n_timesteps: 0
      mpc-imitation-long:  # the longer recipe: cloning, then 5 DAgger rounds (192,000 labels)
        imitation: &taught-long {rounds: 6, envs: 32, steps: 1000}
        n_timesteps: 0
      mpc-imitation-long-ppo:  # mpc-imitation-long, then 1M steps of PPO that keeps the
        # teacher near: the critic fitted alone for 50 rollouts (205k steps), then after each
        # update 40 minibatch steps of the cloning loss on the teacher's pairs
        imitation: {<<: *taught-long, critic_warmup: 50, cloning_steps: 40}
        n_timesteps: !!float 1e6
        eval_freq: 250000
        learning_rate: !!float 1e-4
        policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, log_std_init: -2.5}
      mpc-imitation-rounds10:  # mpc-imitation-long, 9 DAgger rounds (320,000 labels); as
        # every taught run, it saves each round's student: the rounds' ablation from one run
        imitation: {rounds: 10, envs: 32, steps: 1000}
        n_timesteps: 0
      mpc-imitation-long-wide:  # mpc-imitation-long, the actor 256 x 256 (network size alone)
        imitation: *taught-long
        n_timesteps: 0
        policy_kwargs: {net_arch: {pi: [256, 256], vf: [64, 64]}, log_std_init: -1.0}
      mpc-imitation-long-symlog:  # mpc-imitation-long, the actor also fed the signed
        # logarithm of its standardised inputs (small residual motions of order one)
        imitation: {<<: *taught-long, inputs: symlog}
        n_timesteps: 0
      mpc-imitation-long-envelope:  # mpc-imitation-long, taught over the stress suite's
        # conditions: speeds 16.5-20 m/s (not 17-19.5) and light Dryden turbulence
        imitation: *taught-long
        n_timesteps: 0
        env_kwargs: {speed_range: [16.5, 20.0], turbulence: dryden}
      mpc-imitation-long-speeds:  # mpc-imitation-long, taught at 16.5-20 m/s in calm air
        # (the envelope's speeds alone)
        imitation: *taught-long
        n_timesteps: 0
        env_kwargs: {speed_range: [16.5, 20.0]}
      mpc-imitation-long-turbulence:  # mpc-imitation-long, taught at 17-19.5 m/s in light
        # Dryden turbulence (the envelope's turbulence alone)
        imitation: *taught-long
        n_timesteps: 0
        env_kwargs: {turbulence: dryden}
      mpc-imitation-long-turbulence-gust:  # mpc-imitation-long-turbulence, the student told
        # the gust angle now (w_g/U, a vane's reading), which the teacher acts on too
        imitation: *taught-long
        n_timesteps: 0
        env_kwargs: {turbulence: dryden, observe_gust: true}
      mpc-imitation-long-edge:  # mpc-imitation-long, 8 of its 32 teaching rows flown at
        # 19.5-20 m/s (the stress suite's top speeds) instead of the run's 17-19.5
        imitation: &taught-edge {<<: *taught-long, edge_envs: 8, edge_speed_range: [19.5, 20.0]}
        n_timesteps: 0
      mpc-imitation-long-edge-20s:  # mpc-imitation-long-edge, its edge rows flying 20 s
        # episodes (the stress suite's length) across rounds of 10 s: the same labels
        imitation: {<<: *taught-edge, edge_episode_steps: 2000}
        n_timesteps: 0
      mpc-imitation-long-edge-turbulence:  # mpc-imitation-long-edge, its edge rows flown in
        # Dryden turbulence of σ_w 1.0 m/s (the stress suite's middle intensity)
        imitation: {<<: *taught-edge, edge_env_kwargs: {turbulence: dryden,
                                                        turbulence_intensity: 1.0}}
        n_timesteps: 0
      mpc-imitation-long-memory:  # mpc-imitation-long, the full-state student told its last
        # 8 observations (80 ms) as the sensor students are (memory alone)
        frame_stack: 8
        imitation: *taught-long
        n_timesteps: 0
      mpc-imitation-long-pitch30:  # mpc-imitation-long, its teacher scoring its plans with
        # the pitch term weighted 30x (the planner's objective alone: the task's reward stays)
        imitation: {<<: *taught-long, teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-rounds10-pitch30:  # the longer recipe: mpc-imitation-long-pitch30, 9 DAgger
        # rounds (320,000 labels); more rounds buy more once the student, not the teacher,
        # is what limits it (docs/results.md)
        imitation: {rounds: 10, envs: 32, steps: 1000,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-long-pitch30-settled:  # mpc-imitation-long-pitch30, the cloning loss
        # weighing the settled motion's pairs (2 s or more after their reset) 4x the
        # transient's: the RMS pitch scored is the settled motion's (docs/results.md)
        imitation: {<<: *taught-long, settled_weight: 4.0, settled_after: 2.0,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-long-pitch30-stride4:  # mpc-imitation-long-pitch30, 4x the rows, each
        # labelled every 4th step: as many labels at the same teacher time, from 4x the
        # episodes (a row's neighbouring states are nearly alike; docs/results.md)
        imitation: {<<: *taught-long, envs: 128, label_every: 4,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-long-pitch30-cosine:  # mpc-imitation-long-pitch30, each round's fit
        # annealed from the rate to 0 along a half cosine: at a constant rate its training
        # loss stays at its fresh states' error, a floor the annealing lowers (docs/results.md)
        imitation: {<<: *taught-long, lr_schedule: cosine,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-long-pitch30-cosine-rk5:  # the default: mpc-imitation-long-pitch30-cosine
        # taught by the same teacher predicting with 5 RK4 steps of 2 ms a control interval
        # (the task flies 10 of 1 ms): 0.7x the teaching time; its rounds are the first six of
        # mpc-imitation-rounds10-pitch30-cosine-rk5
        imitation: {<<: *taught-long, lr_schedule: cosine,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}, prediction_substeps: 5}}
        n_timesteps: 0
      mpc-imitation-rounds10-pitch30-stride4:  # the longer recipe's 9 DAgger rounds with the
        # stride's rows: 128 rows a round labelled every 4th step (320,000 labels from 4x the
        # episodes); its first six rounds are mpc-imitation-long-pitch30-stride4's
        imitation: {rounds: 10, envs: 128, steps: 1000, label_every: 4,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-rounds10-pitch30-cosine:  # the longer recipe's 9 DAgger rounds, each fit
        # annealed as the default's: its first six rounds are the default run's (a round's
        # schedule is its own fit's, whatever the rounds after it)
        imitation: {rounds: 10, envs: 32, steps: 1000, lr_schedule: cosine,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}}}
        n_timesteps: 0
      mpc-imitation-rounds10-pitch30-cosine-rk5:  # the longer recipe annealed, its teacher
        # predicting with 5 RK4 steps of 2 ms a control interval (the task flies 10 of 1 ms):
        # about 2/3 of the teacher's time for labels of a model no longer the env's to the bit
        imitation: {rounds: 10, envs: 32, steps: 1000, lr_schedule: cosine,
                    teacher_kwargs: {objective: {pitch_weight: 30.0}, prediction_substeps: 5}}
        n_timesteps: 0
      mpc-distilled-wide:  # no teacher flies: a 256 x 256 student fitted afresh (30 epochs,
        # annealed) to the pooled pairs of the exact teacher's annealed recipe's seeds
        # (python train.py --variant mpc-imitation-long-pitch30-cosine --seeds 0:3 first;
        # --pairs-from names other taught runs), each seed's DAgger rounds a different
        # student's states
        imitation: &distilled {pairs_from: [runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-seeds0-2],
                               lr_schedule: cosine}
        n_timesteps: 0
        policy_kwargs: {net_arch: {pi: [256, 256], vf: [64, 64]}, log_std_init: -1.0}
      mpc-distilled:  # mpc-distilled-wide with the default's 64 x 64 actor (the width alone)
        imitation: *distilled
        n_timesteps: 0
      mpc-distilled-wide-dagger:  # the default's three seeds pooled into the 256 x 256
        # student (python train.py --seeds 0:3 first), which then flies 2 DAgger rounds
        # labelled by the default's teacher: the states of its own mistakes, which its
        # sources' students did not fly into
        imitation: &pooled-dagger
          {pairs_from: [runs/ppo-semi-active-mpc-imitation-long-pitch30-cosine-rk5-seeds0-2],
           lr_schedule: cosine, dagger_rounds: 2, envs: 32, steps: 1000,
           teacher_kwargs: {objective: {pitch_weight: 30.0}, prediction_substeps: 5}}
        n_timesteps: 0
        policy_kwargs: &wide {net_arch: {pi: [256, 256], vf: [64, 64]}, log_std_init: -1.0}
      mpc-distilled-wide-dagger4:  # mpc-distilled-wide-dagger with 4 DAgger rounds: its
        # first two are that variant's, bit for bit
        imitation: {<<: *pooled-dagger, dagger_rounds: 4}
        n_timesteps: 0
        policy_kwargs: *wide
      mpc-distilled-wide-dagger6:  # mpc-distilled-wide-dagger with 6 DAgger rounds: its
        # first four are mpc-distilled-wide-dagger4's, bit for bit
        imitation: {<<: *pooled-dagger, dagger_rounds: 6}
        n_timesteps: 0
        policy_kwargs: *wide
      sensors-memory-imitation-long:  # sensors-memory-imitation, taught as mpc-imitation-long
        <<: *sensor-taught
        imitation: *taught-long
      sensors-memory16-imitation-long:  # sensors-memory-imitation-long, the last 16 (160 ms)
        <<: *sensor-taught
        frame_stack: 16
        imitation: *taught-long
      noisy-memory-imitation-long:    # noisy-memory-imitation, taught as mpc-imitation-long
        <<: *sensor-taught
        imitation: *taught-long
        env_kwargs: {observation: sensors, sensor_noise: 0.01, observation_delay: 1}
      mpc-bc:          # ablation: behaviour cloning alone (the MPC's own episodes)
        imitation: {rounds: 1, envs: 32, steps: 1000}
        n_timesteps: 0
      mpc-bc-raw:      # ablation: cloning alone, the inputs not standardised
        imitation: {rounds: 1, envs: 32, steps: 1000, inputs: raw}
        n_timesteps: 0
      randomized:      # the full state on wings spread by ±10 % (domain randomisation)
        env_kwargs: {wing_uncertainty: 0.1}
  nes_env/AirfoilNESDesign-v2:
    eval_freq: 5000
    checkpoint_freq: 10000
    quick:
      n_timesteps: 1024
      n_steps: 128
      batch_size: 128
      n_epochs: 2
      eval_freq: 512
      checkpoint_freq: 512
    variants:
      preview:         # told the coming gust's peak and gradient too (gust preview, as v1)
        env_kwargs: {condition_observed: [speed, gust]}
  nes_env/AirfoilNESDesign-v1:
    eval_freq: 5000
    checkpoint_freq: 10000
    quick:
      n_timesteps: 1024
      n_steps: 128
      batch_size: 128
      n_epochs: 2
      eval_freq: 512
      checkpoint_freq: 512
