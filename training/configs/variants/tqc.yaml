# TQC (sb3-contrib; Kuznetsov et al. 2020) for FlexLaunch-v2: the second algorithm's candidate in
# place of SAC. TQC is SAC with distributional critics (2 critics of 25 quantiles each) whose
# target drops the top 2 quantiles of each: it controls SAC's overestimation of Q, a bias
# that grows with the horizon (gamma 0.995 here) and with the action's reach. Everything
# else is sac.yaml's: the same history, reward, train split, budget and actor network.
# (variants/trpo.yaml, an on-policy second algorithm, lost to SAC on validation: the
# training/runs/README.md section "TRPO".)
# Rule, fixed before its runs: seeds 0-2, each within the 20-minute budget, against sac.yaml's
# three shipped seeds by select.choose_config on (revalidated mean over 3 episodes a case,
# still plants at 0.5 deg, precise plants at 2 deg), as for every config change since the
# chatter. If TQC wins it becomes the second algorithm (tqc.yaml, training/policies/tqc) and
# SAC stays in the benchmark as a third; if it loses, SAC stays the second. The test split is
# flown only after that verdict. Budget, set before any validation was read: a first seed 0
# learnt at 690 steps/s alone on this machine (its updates cost about 1.7x SAC's), so 1M steps
# would take 24 min; 750k were to fit the 20 minutes. Seeds run one after another; seed 0 took
# 1210 s, a test suite beside it for about 5 of its 20 minutes (training/runs/README.md).
FlexLaunch-v2:
  algo: tqc
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py)
  n_timesteps: 750000  # the budget: alone, TQC learnt at 690 steps/s here (SAC 1058 beside another run), 1M would be 24 min; 31k updates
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
    top_quantiles_to_drop_per_net: 2  # TQC's: of each critic's 25 quantiles (its default; 2 critics)
  eval_freq_steps: 150000  # five validations, as SAC's, the last at the end
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 250000
