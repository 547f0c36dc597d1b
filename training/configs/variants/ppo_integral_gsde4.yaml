# variants/ppo_integral.yaml (ppo.yaml as shipped then: the 0.48 s frame tail and the error integral)
# exploring with gSDE (Raffin, Kober & Stulp
# 2021; SB3's use_sde) resampled every 4 steps (40 ms; rl-baselines3-zoo's PPO setting for
# PyBullet), after variants/ppo_integral_gsde.yaml (one draw per rollout) never learnt to fly:
# 64 draws per env and rollout, 3072 per update. Against its two chattering seeds
# (2, 4: 8-9 kN m peak actuator moment on every figure case, against 5 kN m for the others):
# white noise at 100 Hz is itself a chattering command. log_std_init -3: measured initial
# action noise 0.24 of full deflection on the training cases (then shipped: white, 0.37): a noise held
# 40 ms passes more of itself to the vehicle's low frequencies than white noise does.
# The rule, fixed before its runs: a pilot of seeds 0 and 1; if both reach a best validation score
# below 300 (its seeds: 86.8-181; the one-draw gSDE: 853, 858), seeds 2-4 too, and the five
# are decided by select.choose_config against its five seeds on validation.
# Measured: the pilot passed (190, 245); the five revalidated at 388 against 191 (220 against 110
# of 360 failed), no precise plant: it lost (training/runs/README.md).
FlexLaunch-v2:
  algo: ppo
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # or CAPS smoothness for PPO: {temporal: lambda_T, spatial: lambda_S, sigma} (training/caps.py)
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 8, every: 4}  # then every 4th frame back to 48 steps (0.48 s)
  error_integral: {time_s: 2.0, limit: 3.0}  # z += (error / 2 deg) dt / 2 s, clipped at +/-3 (12 deg s; anti-windup)
  dispersion: 1.0
  env_kwargs: {episode_length_s: 60.0, random_step_every_s: 10.0}  # 60 s episodes: 10 s hid divergence at 40 s (issue #14)
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0  # gSDE: measured initial action noise 0.24 (ppo.yaml: -1.0, white, 0.37)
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
    use_sde: true  # gSDE exploration (ppo.yaml: white Gaussian noise)
    sde_sample_freq: 4  # the noise matrix drawn afresh every 4 steps (40 ms), per env
  eval_freq_steps: 500000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 2000000
