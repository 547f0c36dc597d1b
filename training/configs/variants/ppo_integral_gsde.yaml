# variants/ppo_integral.yaml (ppo.yaml as shipped then: the 0.48 s frame tail and the error integral)
# exploring with generalised state-dependent
# noise (gSDE; Raffin, Kober & Stulp 2021, "Smooth exploration for robotic reinforcement
# learning"; SB3's use_sde) in place of PPO's white Gaussian action noise. Against the seeds
# that chatter: two of its five seeds (2, 4) hold 8-9 kN m peak actuator moment on every
# figure case, against 5 kN m for the others, and score worst; seed 4 on fig15_calm spends 0.165
# of its 0.22 mean step cost on the actuator-moment term (seed 3: 0.037). White noise at 100 Hz
# is itself a chattering command: the servo turns it into engine acceleration, so the actuator
# term's gradient sees mostly the noise. gSDE's noise is a linear function of the policy's
# last hidden layer, drawn afresh once per rollout (sde_sample_freq -1, SB3's default): it
# moves with the state and never jumps. log_std_init -2.5 gives a measured initial action noise
# of 0.40 of full deflection on the training cases, against its 0.37 (exp(-1)), so
# the noise's size stays and only its structure changes.
# The rule, fixed before its runs: select.choose_config against its five seeds on validation.
# Measured: it never learnt to fly. Seeds 0 and 1 (6M steps, 9 min each) kept training episodes
# of 130-320 steps (1.3-3.2 s) throughout, against plain PPO's 2000 at 1.2M, and a best validation
# score of 853 and 858 (its seeds: 86.8-181). One noise draw per env and rollout is 48
# independent explorations per update, against 12288 for white noise, and a noise that holds for
# 2.56 s acts on the vehicle as a feedback error it cannot average out. Stopped after two
# seeds, so not decided by the rule's five: out on its own numbers; variants/ppo_integral_gsde4.yaml resamples every 4 steps (training/runs/README.md).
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
    log_std_init: -2.5  # gSDE: measured initial action noise 0.40 (ppo.yaml: -1.0, white, 0.37)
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
    sde_sample_freq: -1  # the noise matrix drawn once per rollout (256 steps), per env
  eval_freq_steps: 500000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 2000000
