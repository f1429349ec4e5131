# ADP for the 4-shuttle fleet of the fleet_n4 task: best-of-6 cheapest insertion with each choice scored by cost
# plus a learned per-vehicle post-decision value, fitted by n-step TD on its own decisions (replay, a target net).
# Run: masp train --config configs/adp_fleet_n4.yaml; 25 minutes on 2 cores (shared); adp:pretrained:fleet_n4.
# Results and history: docs/experiments.md, "A learned value (ADP)".
trainer: adp
env:
  task: fleet_n4  # 10x10, ~44 Poisson requests; driven as the planners drive it (turn actions, guidance off)
adp:
  episodes: 1500  # training episodes, seeds train_seed + i
  train_seed: 20_000_000
  val_seed: 7_000_000  # the value with the best W+IV on these is kept (the task's table seeds are never read)
  val_episodes: 50
  eval_every: 250
  orders: 6  # candidate plans per decision: the insertion orders of reinsert_6
  epsilon_start: 0.2  # a random candidate plan this often, falling linearly ...
  epsilon_end: 0.05  # ... to this
  vehicle_noise: 0.3  # an exploring decision's extra plan sends each request to a random vehicle this often
  hidden: [64, 64]
  scale: 100.0  # passenger-steps per unit of the net's output
  learning_rate: 1.0e-3
  batch_size: 256
  replay_size: 60_000  # decisions
  warmup: 2_000  # decisions stored before the first update
  updates_per_episode: 20
  target_every: 250  # updates between two copies into the target net
  n_step: 5  # the next 5 steps' realised cost, then the target net's best plan score
  value_weights: [0.5, 1.0]  # the best value tried at these weights on the validation block; the best kept
  seed: 0
  torch_threads: 1  # the machine's cores are shared: one thread (docs/experiments.md, "N = 4: the recipe")
