# The shipped ppo.yaml (1.76 s history, error integral) trained on a heavier action-rate weight:
# training_reward_weights {rate: 1.0} in place of the env's 0.1 (RewardWeights: w (a - a_prev)^2),
# in the training envs only; validation, and every choice between runs, still scores the env's
# cost. Why: off the 2 deg step the shipped policy chatters at 50 Hz (period 2; see
# variants/ppo_caps_t.yaml), a jump of 0.8-1.0 of full scale every step, which the env's weight
# prices at 0.1 x 0.9 = 0.09 a step against the exploration noise's 0.1 x 2 sigma^2 = 0.005 at
# the final sigma 0.15. Ten times the weight: a first try, not a tuned value.
# The rules, fixed before its runs: as variants/ppo_caps_t.yaml's.
FlexLaunch-v2:
  algo: ppo
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # or CAPS smoothness for PPO: {temporal: lambda_T, spatial: lambda_S, sigma} (training/caps.py)
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 16, every: 10}  # then every 10th frame back to 176 steps (1.76 s; variants/ppo_integral.yaml: 8 every 4, 0.48 s)
  error_integral: {time_s: 2.0, limit: 3.0}  # z += (error / 2 deg) dt / 2 s, clipped at +/-3 (12 deg s; anti-windup)
  dispersion: 1.0
  training_reward_weights: {rate: 1.0}  # the training envs' action-rate weight (env: 0.1); validation keeps the env's
  env_kwargs: {episode_length_s: 60.0, random_step_every_s: 10.0}  # 60 s episodes: 10 s hid divergence at 40 s (issue #14)
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0
  hyperparams:
    n_steps: 256
    batch_size: 3072
    n_epochs: 10
    gamma: 0.995  # a 2 s horizon at 100 Hz (0.99: 1 s, shorter than the rigid loop's time constant)
    gae_lambda: 0.95
    learning_rate: lin_3.0e-4  # linear to 0 (rl-baselines3-zoo notation): 0.970 of test episodes over 5 seeds against 0.954, on the +/-4 deg steps (training/runs/README.md)
    clip_range: 0.2
    ent_coef: 0.0
    max_grad_norm: 0.5
  eval_freq_steps: 500000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 2000000
