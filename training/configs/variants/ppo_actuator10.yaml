# The shipped ppo.yaml (1.76 s history, error integral) trained on a heavier actuator-moment weight:
# training_reward_weights {actuator: 10.0} in place of the env's 4.0 (RewardWeights: the cost term
# w (M_e / 10 kN m)^2), in the training envs only; validation, and every choice between runs,
# still scores the env's cost. Why: on the test split the shipped seeds' peak actuator moment on
# the 0.5 deg step is 3.17 kN m against PD's 2.48 (the effort check fails), and 3.17 on the 1 deg
# step too: the peak was read then as the gust response of the moderate turbulence those cases
# fly in, not the command's (wrong: it is a 50 Hz chatter at small commands, there without
# turbulence too; variants/ppo_caps_t.yaml). The score check passes with room (IQM 0.064
# against PD's 0.102), so some tracking can be traded for a gentler actuator. 2.5 times the
# weight: a first try, not a tuned value.
# The rule, fixed before its runs: seeds 0-4, decided by select.choose_config against the then
# shipped ppo.yaml's (now variants/ppo_integral_tail2s.yaml) five seeds on validation (which scores the env's cost, weight 4).
# Measured: 190 against 198, four precise plants against seven: the then shipped config stayed
# (training/runs/README.md).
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
  training_reward_weights: {actuator: 10.0}  # the training envs' actuator-moment weight (env: 4.0); validation keeps the env's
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
