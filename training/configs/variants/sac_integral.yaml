# The shipped sac.yaml with the running integral of the pitch error as a fifth input of each
# frame, as variants/ppo_integral.yaml (training.policy.check_error_integral): z_k = clip(z_(k-1)
# + e_k dt / 2 s, -3, 3). Decided against sac.yaml by select.choose_config on validation, three
# seeds (training/runs/README.md).
FlexLaunch-v2:
  algo: sac
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py): null for sac
  n_timesteps: 1000000  # 24 envs, one gradient step per vector step: about 42k updates (959-1125 s per seed here beside another run)
  envs_per_scenario: 1
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 8, every: 4}  # then every 4th frame back to 48 steps (0.48 s)
  error_integral: {time_s: 2.0, limit: 3.0}  # z += (error / 2 deg) dt / 2 s, clipped at +/-3 (12 deg s): sac.yaml has none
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
