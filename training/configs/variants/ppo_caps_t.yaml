# The then shipped ppo.yaml (1.76 s history, error integral; now variants/ppo_integral_tail2s.yaml)
# with CAPS's temporal smoothness term
# only (training/caps.py: lambda_T 1, lambda_S 0; the phase has an Adam of its own, so with one
# term its weight sets no scale, only its direction). Why: off the 2 deg step the then shipped policy
# chatters. With a 0 or 0.5 deg command and no turbulence, seed 1's action alternates sign every
# step (period 2, 50 Hz; lag-1 autocorrelation -0.97 to -1.00, std 0.46-0.52 of full scale, also
# with its sampled actions), and seeds 0 and 4 do the same at 0.5 deg. Through the servo that is
# 2.0-3.0 kN m RMS of actuator moment: the effort check's 0.5 deg peak (3.17 kN m against PD's
# 2.48) is this chatter, not a gust response as the last note said (it is there without
# turbulence). The mean action's step-to-step jump is what CAPS's temporal term penalises.
# The rules, fixed before its runs (training/runs/README.md):
# - pilot: seed 0 continues to five seeds if its best validation is below 300 (it learns to fly)
#   and select --settled --step-deg 0.5 finds more still plants (actuator-moment RMS below
#   select.CYCLE_MOMENT_KN_M) than the shipped seed 0's; beside variants/ppo_rate1.yaml (shipped
#   since as ppo.yaml), the one
#   with more still plants continues (a tie: the lower best validation);
# - five seeds: select.choose_config against the then shipped config's five seeds on (revalidated mean, still
#   plants at 0.5 deg, precise plants at 2 deg), the counts ranked in that order;
# - added after both pilots, before any five-seed result: if the variant that continued loses
#   the five-seed rule, the other one, having passed its pilot rule, continues to five seeds and
#   meets the same rule against the then shipped config.
# Pilots (seed 0, 6M steps): this config's best validation 252, 7 still plants at 0.5 deg (the
# shipped seed 0: 0); ppo_rate1.yaml's 124 and 5. Both passed; this one continued.
# Measured: seeds 0-2 revalidated at 261, 351 and 468, so seeds 3 and 4 would have needed a
# combined mean score of 6.7 or less to come within the slack of 197.7 (no seed of any config
# has revalidated below 150); they were stopped, and ppo_rate1.yaml continued and shipped
# (training/runs/README.md).
FlexLaunch-v2:
  algo: ppo
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: {temporal: 1.0, spatial: 0.0, sigma: 0.0}  # CAPS's temporal term only (training/caps.py): against the 50 Hz chatter
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16  # the newest frames, every one
  frame_tail: {frames: 16, every: 10}  # then every 10th frame back to 176 steps (1.76 s; variants/ppo_integral.yaml: 8 every 4, 0.48 s)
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
