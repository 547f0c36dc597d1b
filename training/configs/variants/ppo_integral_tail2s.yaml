# The shipped ppo.yaml (error integral, frame tail) with a tail four times as long: 16 older frames,
# 10 steps apart, back to 1.76 s (frame_tail {frames: 16, every: 10}; ppo.yaml: 8 every 4, 0.48 s):
# 32 frames of 5, 160 inputs. Why: on the calm train plants (nominal model, 2 deg step; the
# command's spectrum over the last 30 of 60 s) every ppo.yaml seed holds the paper's sloshing with
# gyros in a limit cycle at 0.83-0.97 Hz (command standard deviation 0.74-0.83 of full deflection,
# actuator moment 1.0-1.5 kN m RMS), where the LQG, which estimates the slosh states, settles to
# 1e-6 deg; the commands of seeds 3 and 4 cycle at 2.4 Hz on spring-mass sloshing with gyros
# (0.7-1.9 kN m RMS), seed 2's at 0.9 Hz on every plant. (python -m training.select --settled
# names the pitch error's cycle over the last 10 s: training/runs/README.md.) A 0.48 s history holds less than half a period of a 0.9 Hz oscillation;
# 1.76 s holds one and a half. ("Longer histories": issue #14 item 7.)
# The rule, fixed before its runs: seeds 0-4, decided by select.choose_config against ppo.yaml's five
# seeds on validation.
FlexLaunch-v2:
  algo: ppo
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # or CAPS smoothness for PPO: {temporal: lambda_T, spatial: lambda_S, sigma} (training/caps.py)
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 16, every: 10}  # then every 10th frame back to 176 steps (1.76 s; ppo.yaml: 8 every 4, 0.48 s)
  error_integral: {time_s: 2.0, limit: 3.0}  # z += (error / 2 deg) dt / 2 s, clipped at +/-3 (12 deg s; anti-windup)
  dispersion: 1.0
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
