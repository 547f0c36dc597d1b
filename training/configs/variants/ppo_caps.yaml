# PPO with CAPS smoothness (training/caps.py): the shipped PPO config plus the smoothness phase.
# First tried with two defects, since fixed (found in review): the temporal pairs read SB3's
# episode starts in the wrong layout (pairs across resets kept, others dropped) and the phase
# stepped PPO's own Adam (its momentum moved the policy at any weight). That run never learnt
# to fly: seed 0 (6M steps, 1177 s) had training episodes of 260-330 steps (2.6-3.3 s) from
# start to end and a best validation mean score of 850 (the shipped config's seed 0: 212, its
# episodes a median 2103 steps after 1.2M); seed 1 the same, stopped at 2.6M steps. The fixed
# phase: training/runs/README.md.
# Trained on the randomised mixture of flexlaunch_env/sim/scenarios.py (training_mixture: the 24
# benchmark cases x envs_per_scenario, random steps of up to +/-6 deg: TRAINING_DISTRIBUTION).
FlexLaunch-v2:
  algo: ppo
  reward: env  # the env's exp(-c); 'tolerance', 'cost' and 'log_cost' were tried (training/runs/README.md)
  normalize_reward: false  # true: SB3 VecNormalize on the reward only
  smoothness: {temporal: 1.0, spatial: 0.5, sigma: 0.05}  # CAPS (training/caps.py): against the chatter of PPO seed 3 (issue #14)
  n_timesteps: 6000000
  envs_per_scenario: 2
  frame_stack: 16
  dispersion: 1.0
  env_kwargs: {episode_length_s: 60.0}  # 60 s episodes: 10 s hid divergence at 40 s (issue #14)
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
