# MAPPO for 8 shuttles on a 20x20 grid; the recipe of configs/mappo_n4_turn.yaml (heading frame,
# cloned reinsertion dispatcher + DAgger, MAPPO with the cloning loss). Not trained yet.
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
  max_waiting_observed: 6
  max_onboard_observed: 4  # = capacity: every onboard passenger is visible
  action_masks: true
  stay_action: true
  guidance: "off"  # planners drive with guidance off: every method sees the same dynamics
  # The fleet's objective, shared (see configs/mappo_n4_turn.yaml: it needs the cloned start).
  reward: service
  reward_sharing: team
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
