# A variant tried for issue #14 (training/runs/README.md), against the shipped training/configs/ppo.yaml:
# PPO on -log(1 + c), VecNormalize on the reward; validation then on the training reward. Test split
# (5 per case): 115/125, IQM 0.31.
FlexLaunch-v2:
  algo: ppo
  reward: log_cost
  normalize_reward: true
  smoothness: null  # or CAPS smoothness for PPO: {temporal: lambda_T, spatial: lambda_S, sigma} (training/caps.py)
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16
  dispersion: 1.0
  env_kwargs: {episode_length_s: 60.0, random_step_max_deg: 4.0}  # 60 s episodes; the +/-4 deg steps of the train split when it was tried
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
    learning_rate: 3.0e-4  # as it was run: constant (the shipped config's decays linearly since)
    clip_range: 0.2
    ent_coef: 0.0
    max_grad_norm: 0.5
  eval_freq_steps: 500000
  eval_episodes_per_scenario: 1
  checkpoint_freq_steps: 2000000
