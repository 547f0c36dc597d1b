# The shipped sac.yaml with PPO's two latest changes: the 1.76 s history (frame_tail: 16 older
# frames every 10 steps, as ppo.yaml; the shipped SAC's 0.48 s tail holds less than one period of
# the 1.4 Hz spring-mass sloshing cycle its seeds keep at a 0.5 deg step, 1.3-2.3 kN m on
# spring-mass sloshing with ideal sensors) and the action-rate weight of 1 in training
# (training_reward_weights {rate: 1.0}; validation keeps the env's cost). Two changes at once:
# a last try for SAC in this round's time, not a separation of the two.
# The rule, fixed before its runs: seeds 0-2, select.choose_config against sac.yaml's three
# seeds on (revalidated mean, still plants at 0.5 deg, precise plants at 2 deg): sac.yaml's
# 187, 5 and 5 (training/runs/README.md).
# Measured: revalidated 193.9, 190.7 and 207.9 (mean 197.5, inside the slack of 187), five still
# plants at 0.5 deg (as sac.yaml), three precise plants at 2 deg against five: sac.yaml stays.
# Seed 0 cycles at 1 Hz, 2.5-3.2 kN m, on nearly every plant; the 1.4 Hz cycle on spring-mass
# sloshing with ideal sensors stays on every seed (training/runs/README.md). Runs not kept.
FlexLaunch-v2:
  algo: sac
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py): null for sac
  n_timesteps: 1000000  # 24 envs, one gradient step per vector step: about 42k updates (959-1125 s per seed here beside another run)
  envs_per_scenario: 1
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 16, every: 10}  # then every 10th frame back to 176 steps (1.76 s; sac.yaml: 8 every 4, 0.48 s)
  dispersion: 1.0
  training_reward_weights: {rate: 1.0}  # the training envs' action-rate weight (env: 0.1); validation keeps the env's
  env_kwargs: {episode_length_s: 60.0, random_step_every_s: 10.0}  # 60 s episodes: 10 s hid divergence at 40 s (issue #14)
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [128, 128]
  hyperparams:
    learning_rate: 3.0e-4
    buffer_size: 1000000
    batch_size: 256
    learning_starts: 10000
    train_freq: 1
    gradient_steps: 1
    gamma: 0.995  # a 2 s horizon at 100 Hz (0.99: 1 s, shorter than the rigid loop's time constant)
    tau: 0.005
  eval_freq_steps: 200000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 500000
