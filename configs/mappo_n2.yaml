# MAPPO for 2 shuttles on a 10x10 grid; the recipe of configs/mappo_n4.yaml (stop actions, heading
# frame, a clone of the best-of-6-orders reinsertion dispatcher + DAgger, MAPPO with the cloning loss).
#
# Demand: 2 requests at t = 0, then Poisson(0.2) per step for 100 steps (~22 requests): the same 0.1
# requests per shuttle per step as N=4. Measured with the cheapest-insertion dispatcher (20 seeds):
# 100% served, mean load 0.78 per shuttle, W 8.5, IV 8.2, episodes end at ~115 steps. At Poisson(0.3)
# the load reaches 1.25 and W 12: past "busy". The 200-step limit leaves margin to clear the demand.
trainer: mappo
env:
  n_shuttles: 2
  grid_size: 10
  capacity: 4
  start_cells: [[2, 5], [7, 5]]  # spread over the grid, like the dispatcher's idle cells
  demand: poisson
  initial_requests: 2
  poisson_rate: 0.2
  poisson_horizon: 100
  max_cycles: 200
  observation: full
  observation_frame: heading
  action_mode: stop  # hold, home, one of the onboard drop-offs or listed pickups; the env steers
  max_waiting_observed: 6
  max_onboard_observed: 4  # = capacity: every onboard passenger is visible
  action_masks: true
  stay_action: true
  guidance: "off"  # planners drive with guidance off: every method sees the same dynamics
  # The fleet's objective, shared (see configs/mappo_n4.yaml: it needs the cloned start).
  reward: service
  reward_sharing: team
# Clone the best-of-6-orders reinsertion dispatcher (see configs/mappo_n4.yaml): 4000 episodes of
# ~230 shuttle-steps (0.9M samples).
pretrain:
  expert: reinsert_6
  n_episodes: 4000
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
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
  bc_coef: 0.5
  ent_coef: 0.001
  hidden_sizes: [256, 256]
  activation: relu
  seed: 0
  torch_threads: 2  # the fits dominate: both cores (reruns then differ in the last digits)
  checkpoint_every: 20  # every 20k env steps; update_000020.pt is the clone with its warmed-up critic
