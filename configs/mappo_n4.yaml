# MAPPO (shared actor, centralized critic) for a fleet of 4 shuttles on a 10x10 grid, warm-started by
# cloning a planner into the actor. Each action names a stop (action_mode: stop) and the env steers
# there; configs/mappo_n4_turn.yaml is the earlier recipe on the paper's turn actions.
extends: env/fleet_n4.yaml
trainer: mappo
# Clone the best-of-6-orders reinsertion dispatcher (cheapest insertion of every open request, re-built
# each step, keeping the cheapest of 6 insertion orders: a Markov expert 4% better than one order).
# The clone improves with data (measured, BC on the one-order reinsertion dispatcher: 2000 episodes
# 14.76 W+IV, 4000 episodes 14.57; held-out agreement 86.5% and 88.0%).
pretrain:
  expert: reinsert_6
  n_episodes: 4000
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
  # DAgger: the clone drives (500 episodes a round), the expert labels, clone again on everything.
  # Without these rounds: clone 14.35 W+IV, 14.32 after MAPPO; with 2: 14.21, 14.24; with 4: 14.23, 14.25.
  dagger_rounds: 2
  dagger_episodes: 500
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
  bc_coef: 0.5  # the cloning loss stays in the actor's objective (without it MAPPO drifts from the clone)
  ent_coef: 0.001
  hidden_sizes: [256, 256]
  activation: relu
  seed: 0
  # The clone's fits dominate the run: both cores. Two threads make the fits differ in the last digits
  # between runs (two runs' first clone: 90.45% and 90.50% agreement); 1 thread gives bit-identical runs.
  torch_threads: 2
  checkpoint_every: 20  # every 20k env steps; update_000020.pt is the clone with its warmed-up critic
