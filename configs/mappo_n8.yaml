# MAPPO for 8 shuttles on a 20x20 grid; the recipe of configs/mappo_n4.yaml (stop actions, heading
# frame, a clone of the best-of-6-orders reinsertion dispatcher + DAgger, MAPPO with the cloning loss).
#
# Demand: 8 requests at t = 0, then Poisson(0.4) per step for 100 steps (~48 requests; trips are twice
# as long as on 10x10). Measured with the cheapest-insertion dispatcher (20 seeds): 100% served, mean
# load 0.70 per shuttle, W 8.1, IV 15.1, episodes end at ~129 steps. At Poisson(0.6) the load is 1.07
# and some episodes no longer clear within 250 steps. The limit is 250: trips are longer.
trainer: mappo
env:
  n_shuttles: 8
  grid_size: 20
  capacity: 4
  start_cells: [[3, 3], [10, 3], [16, 3], [3, 10], [16, 10], [3, 16], [10, 16], [16, 16]]  # spread over the grid, like the dispatcher's idle cells
  demand: poisson
  initial_requests: 8
  poisson_rate: 0.4
  poisson_horizon: 100
  max_cycles: 250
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
# Clone the best-of-6-orders reinsertion dispatcher (see configs/mappo_n4.yaml). An episode here has
# ~1,150 shuttle-steps (N=4: ~460), so 1500 episodes give about the data N=4 clones from (1.7M samples).
pretrain:
  expert: reinsert_6
  n_episodes: 1500
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
  dagger_rounds: 2
  dagger_episodes: 200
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
