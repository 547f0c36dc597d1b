# SAC for FlexLaunch-v2 (rl-baselines3-zoo style). Off-policy: fewer envs, more gradient steps.
# Trained on the train split's cases commanded as random staircases, as PPO (ppo.yaml): a new
# random level every 10 s (random_step_every_s). The policy sees PPO's history: the last 16
# sensed observations and 8 older ones, 4 steps apart, back to 0.48 s (frame_tail). Trained as
# variants/sac_tail.yaml (git history, the parent of commit dae2c05); chosen over 48 frames
# (variants/sac_stack48.yaml; 16 frames: variants/sac_stack16.yaml) on validation by
# select.choose_config (training/runs/README.md).
FlexLaunch-v2:
  algo: sac
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py): null for sac
  n_timesteps: 1000000  # 24 envs, one gradient step per vector step: about 42k updates (959-1125 s per seed here beside another run)
  envs_per_scenario: 1
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 8, every: 4}  # then every 4th frame back to 48 steps (0.48 s)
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
