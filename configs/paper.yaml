# GAIL then PPO with the paper's training schedule (Kim & Dimitrijevic 2026, Table 1), one shuttle in the
# published env (faithful: true), from 125 demonstrations of the nearest-neighbour planner.
# Run: masp train --config configs/paper.yaml   (or `masp reproduce`); 8.0 minutes on 2 cores.
# Results: README.md, "The paper setup, 1000 seeded episodes"; history: docs/experiments.md, "Paper reproduction".
env:
  preset: paper
  faithful: true
seed: 0
n_envs: 8
expert:
  policy: nearest
  n_episodes: 125
policy:
  net_arch: [64, 64]
  activation: tanh
gail:
  demo_batch_size: 512
  n_disc_updates_per_round: 2
  disc_learning_rate: 1.0e-4
  reward_hidden_sizes: [32, 32]
  normalize_input: true
  fixed_horizon: false
stage_defaults:
  learning_rate: 1.0e-4
  n_steps: 1024
  batch_size: 4096
  clip_range: 0.2
  gamma: 0.99
  n_epochs: 10
  gae_lambda: 0.95
stages:  # each stage is rounded up to whole rounds of n_steps x n_envs = 8192 steps
  - {algo: gail, timesteps: 200000, ent_coef: 0.02}
  - {algo: gail, timesteps: 200000, ent_coef: 0.01}
  - {algo: gail, timesteps: 400000, ent_coef: 0.001}
  - {algo: ppo, timesteps: 200000, ent_coef: 0.02}
  - {algo: ppo, timesteps: 200000, ent_coef: 0.01}
  - {algo: ppo, timesteps: 400000, ent_coef: 0.001}
eval:
  n_episodes: 100
  seed: 1000000
  deterministic: true
