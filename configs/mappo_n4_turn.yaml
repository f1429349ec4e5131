# MAPPO (shared actor, centralized critic) for a fleet of 4 shuttles on a 10x10 grid, warm-started by
# cloning the reinsertion dispatcher into the actor, with the paper's turn actions (forward, left,
# right, stay). configs/mappo_n4.yaml, with stop actions, supersedes it; IPPO: configs/ippo_n4_turn.yaml.
extends: env/fleet_n4.yaml
trainer: mappo
env:
  action_mode: turn  # forward / left / right / stay
# Clone the reinsertion dispatcher (cheapest insertion of every open request, re-planned each step: a
# Markov expert, so DAgger's labels on states the actor reaches are consistent), then DAgger rounds.
pretrain:
  expert: reinsert
  n_episodes: 300
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  dagger_rounds: 4
  dagger_episodes: 100
  dagger_epochs: 10
# Fine-tuning. Measured (100 episodes, previous observation layout): the clone alone 15.7 W+IV; plain
# MAPPO on top drifted away from it (16.7 after 160 updates, 17.1 after 200); with the cloning loss
# kept in the actor's objective (bc_coef 0.5) it stays at 15.7-15.8 but does not improve either.
mappo:
  total_timesteps: 300_000
  n_envs: 8
  n_steps: 125
  n_epochs: 5
  n_minibatches: 4
  clip_coef: 0.2
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  critic_input: agent_specific
  critic_warmup_updates: 20  # 20k env steps that fit the critic to the cloned actor before it moves
  bc_coef: 0.5
  ent_coef: 0.001
  hidden_sizes: [256, 256]
  activation: relu
  seed: 0
  torch_threads: 1
  checkpoint_every: 20  # every 20k env steps; update_000020.pt is the clone with its warmed-up critic
