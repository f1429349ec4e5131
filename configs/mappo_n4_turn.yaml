# MAPPO for the 4-shuttle fleet of the fleet_n4 task with the paper's turn actions (forward, left,
# right, stay), warm-started by cloning the one-order reinsertion dispatcher (300 episodes + 4 DAgger
# rounds): the earlier recipe, superseded by configs/mappo_n4.yaml's stop actions.
# Run: masp train --config configs/mappo_n4_turn.yaml; not timed here.
# Results: README.md, "Fleet results (N = 4"; history: docs/experiments.md, "N = 4: turn actions".
trainer: mappo
env:
  task: fleet_n4
  action_mode: turn  # forward / left / right / stay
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
