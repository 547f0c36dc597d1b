# PPO for FlexLaunch-v2 (rl-baselines3-zoo style: one block per env id).
# Trained on the randomised mixture of flexlaunch_env/sim/scenarios.py (training_mixture: the 24
# benchmark cases x envs_per_scenario, random steps of up to +/-6 deg: TRAINING_DISTRIBUTION),
# commanded as random staircases: a new random level every 10 s (random_step_every_s; each
# level within +/-6 deg of zero and of the last), so a 60 s episode holds six transients, not
# one. Validation (EvalCallback) flies the staircases too.
# The policy sees the last 16 sensed observations and 16 older ones, 10 steps apart, back to
# 1.76 s (frame_tail; training.policy.history_frames), each with the running integral of the
# pitch error (error_integral; training.policy.check_error_integral): 32 frames of 5, 160
# inputs. The training envs weigh the action's rate ten times the env's weight
# (training_reward_weights {rate: 1.0}, RewardWeights: w (a - a_prev)^2; validation, and so
# every choice between runs, scores the env's own cost), against the 50 Hz chatter the
# previous config's seeds held at small commands (period 2: seed 1's action alternated sign
# every step at 0 and 0.5 deg, 2.4 kN m RMS of actuator moment; select --settled --step-deg 0.5).
# Trained as variants/ppo_rate1.yaml (git history: the parent of the commit that shipped it);
# chosen over the previous config (variants/ppo_integral_tail2s.yaml, its runs in git at
# e77c484) on validation by select.choose_config on (mean, still plants at 0.5 deg, precise
# plants at 2 deg), fixed before the runs: 187 against 198, seven still plants against none,
# seven precise plants each (training/runs/README.md).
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
