# SAC for FlexLaunch-v2 (rl-baselines3-zoo style). Off-policy: fewer envs, more gradient steps.
# Trained on the train split's cases commanded as random staircases, as PPO (ppo.yaml): a new
# random level every 10 s (random_step_every_s). The policy sees the last 48 sensed observations
# (0.48 s), as PPO's; the 16-frame config it replaced is variants/sac_stack16.yaml. On the same
# 72 validation episodes per seed this one scores better on 3 of 3 seeds (mean 217 against 272,
# 70 against 101 failed of 216); by the runs' own best validation scores (24 episodes, the best
# of five evaluations) it is 2-5 worse on each seed (training/runs/README.md).
FlexLaunch-v2:
  algo: sac
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: null  # CAPS smoothness is PPO only (training/caps.py): null for sac
  n_timesteps: 1000000  # 24 envs, one gradient step per vector step: about 42k updates (876-1044 s per seed here beside another run)
  envs_per_scenario: 1
  frame_stack: 48  # 0.48 s of history (16: 0.16 s), as ppo.yaml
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
