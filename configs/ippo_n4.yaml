# IPPO (parameter-shared SB3 PPO; each shuttle's critic sees only its own observation) for the 4-shuttle
# fleet of the fleet_n4 task, with the reward and PPO settings of configs/mappo_n4_scratch.yaml:
# the pure-RL baseline. SB3 counts shuttle-steps: 2.8M = MAPPO's 700k env steps of 4 shuttles.
# Run: masp train --config configs/ippo_n4.yaml; not timed here.
# Results: README.md, "Fleet results (N = 4"; history: docs/experiments.md, "N = 4: from scratch, and IPPO".
trainer: ippo
env:
  task: fleet_n4
  reward: paper
  reward_sharing: individual
ippo:
  total_timesteps: 2_800_000
  n_envs: 8
  n_steps: 125  # per shuttle slot: 8 copies x 4 shuttles x 125 = 4000 samples per update, as MAPPO
  batch_size: 1000  # four mini-batches, as MAPPO
  n_epochs: 5
  learning_rate: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  hidden_sizes: [128, 128]
  seed: 0
