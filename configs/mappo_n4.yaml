# MAPPO (shared actor, centralized critic) for the 4-shuttle fleet of the fleet_n4 task, warm-started
# by cloning the best-of-6-orders reinsertion dispatcher (4000 noisy episodes + 2 DAgger rounds), then 300k
# env steps with the cloning loss kept. mappo_n2/n8, _seed1 and _wide extend it.
# Run: masp train --config configs/mappo_n4.yaml; 28 minutes on 2 cores.
# Results: README.md, "Fleet results (N = 4"; history: docs/experiments.md, "N = 4: the recipe".
trainer: mappo
env:
  task: fleet_n4  # 10x10, ~44 Poisson requests, stop actions, the team's service reward (docs/tasks.md)
pretrain:
  expert: reinsert_6
  n_episodes: 4000
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
  dagger_rounds: 2  # the clone drives, the expert labels, clone again on everything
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
  bc_coef: 0.5  # the cloning loss stays in the actor's objective
  ent_coef: 0.001
  hidden_sizes: [256, 256]
  activation: relu
  seed: 0
  torch_threads: 2  # the fits dominate: both cores (reruns then differ in the last digits; 1: bit-identical)
  checkpoint_every: 20  # every 20k env steps; update_000020.pt is the clone with its warmed-up critic
  env_backend: objects  # the shipped model's copies; mappo_n4_batched.yaml runs the same on the array core
