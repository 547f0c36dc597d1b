# TRPO (sb3-contrib) for FlexLaunch-v2: the second algorithm's candidate in place of SAC.
# Why an on-policy algorithm: SAC is update-bound on this machine. Its shipped runs collect
# 5000 env steps/s before learning starts and 1058/s on average once it learns (training/runs/sac_seed0
# progress.csv): about 18 of every 23 ms go to its one gradient step per vector step, so its
# 20-minute budget buys 41k updates on 1M samples, where the cheap batched simulator gives an
# on-policy learner 6M samples. TRPO takes a natural-gradient step under a KL bound (with a line
# search) where PPO takes clipped SGD steps: the same policy class, another optimiser.
# Everything the policy reads and trains on is ppo.yaml's (history, error integral, train split,
# staircases, action-rate weight), so the comparison between the two is the optimiser's.
# Rule, fixed before its runs: seeds 0-2, each within the 20-minute budget, against sac.yaml's
# three shipped seeds by select.choose_config on (revalidated mean over 3 episodes a case,
# still plants at 0.5 deg, precise plants at 2 deg), as for every config change since the
# chatter. If TRPO wins it becomes the second algorithm (trpo.yaml, training/policies/trpo) and
# SAC stays in the benchmark as a third; if it loses, SAC stays the second. The test split is
# flown only after that verdict.
FlexLaunch-v2:
  algo: trpo
  reward: env
  normalize_reward: false
  smoothness: null
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16
  frame_tail: {frames: 16, every: 10}
  error_integral: {time_s: 2.0, limit: 3.0}
  dispersion: 1.0
  training_reward_weights: {rate: 1.0}
  env_kwargs: {episode_length_s: 60.0, random_step_every_s: 10.0}
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0
  hyperparams:
    n_steps: 128  # 6144 samples a policy step: 977 natural-gradient steps in 6M
    batch_size: 1536  # the critic's minibatch
    n_critic_updates: 10  # critic epochs per rollout (4 minibatches each)
    learning_rate: 1.0e-3  # the critic's (rl-baselines3-zoo's TRPO)
    gamma: 0.995
    gae_lambda: 0.95
    target_kl: 0.01
    cg_max_steps: 15
    cg_damping: 0.1
  eval_freq_steps: 500000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 2000000
