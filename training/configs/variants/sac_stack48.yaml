# The shipped SAC config until the frame tail (sac.yaml): the same random staircases with the
# last 48 sensed observations (0.48 s). Its three runs (seeds 0-2) shipped seed 2 and are in the
# git history (commit dae2c05, training/runs/sac_seed*); on the test split they held 500, 499 and
# 500 of 500 and passed none of the four checks. training/runs/README.md compares it with the
# frame tail on validation (select.choose_config).
FlexLaunch-v2:
  algo: sac
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py): null for sac
  n_timesteps: 1000000  # 24 envs, one gradient step per vector step: about 42k updates (876-1044 s per seed here beside another run)
  envs_per_scenario: 1
  frame_stack: 48  # 0.48 s of history (16: 0.16 s), as ppo.yaml
  dispersion: 1.0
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
