# configs/mappo_n4.yaml with a wider, deeper actor (and critic) that also sees the shuttle's id, so it
# knows where "home" is. Fitted for 10 epochs on 400k joint steps of the N = 4 cloning data, [512, 512, 512]
# matches the expert's actions 1 point more often held out than [256, 256] (benchmarks/clone_capacity.py),
# the id adds 0.3; each epoch costs about 3x, so the fits run 20 and 8 epochs instead of 30 and 10.
# Measured (60 minutes on 2 cores; 200 seeded episodes, benchmarks/fleet_experiment.py): the clone fits 95%
# of its labels (90% with [256, 256]) yet drives no better: clone 14.28, MAPPO 14.27 W+IV, against 14.21
# and 14.24 for mappo_n4.yaml and 14.33 for the insertion dispatcher.
#
# MAPPO (shared actor, centralized critic) for a fleet of 4 shuttles on a 10x10 grid, warm-started by
# cloning a planner into the actor. Each action names a stop (action_mode: stop) and the env steers
# there; configs/mappo_n4_turn.yaml is the earlier recipe on the paper's turn actions.
#
# Demand: 4 requests at t = 0, then Poisson(0.4) per step for 100 steps (~44 requests). Measured with
# the cheapest-insertion dispatcher (20 seeds): 100% served, mean load 0.83 passengers per shuttle,
# W 5.9, IV 8.7, episodes end at ~115 steps: busy, not overwhelmed. The 200-step limit clears the
# demand with margin for a learned policy; whatever is still waiting or onboard then is counted as
# unserved in the report.
trainer: mappo
env:
  n_shuttles: 4
  grid_size: 10
  capacity: 4
  start_cells: [[2, 2], [7, 2], [2, 7], [7, 7]]  # one per quadrant, like the dispatcher's idle cells
  demand: poisson
  initial_requests: 4
  poisson_rate: 0.4
  poisson_horizon: 100
  max_cycles: 200
  observation: full
  # Offsets as (ahead, right) of each shuttle's heading (see mappo_n4_turn.yaml for what it bought).
  observation_frame: heading
  # Hold, home, one of the 4 onboard drop-offs or one of the 6 nearest pickups. Every planner drives
  # the same episodes this way as with turns; a clone of one fits far better: with turn actions the
  # clone's steering errors compound (measured, 300 episodes + 4 DAgger rounds of the reinsertion
  # dispatcher: clone 15.35 W+IV with turns, 14.97 with stops).
  action_mode: stop
  max_waiting_observed: 6  # ~2.4 requests wait on average; 6 nearest covers the busy moments
  max_onboard_observed: 4  # = capacity: every onboard passenger is visible
  action_masks: true
  stay_action: true
  guidance: "off"  # planners drive with guidance off: every method sees the same dynamics
  # The objective itself, shared by the fleet: -0.1 per passenger per step waiting or riding. From
  # scratch this reward collapses a fleet to "stay" (one shuttle's move gets too little credit); from
  # a cloned actor with a warmed-up critic it does not.
  reward: service
  reward_sharing: team
# Clone the best-of-6-orders reinsertion dispatcher (cheapest insertion of every open request, re-built
# each step, keeping the cheapest of 6 insertion orders: a Markov expert 4% better than one order).
# The clone improves with data (measured, BC on the one-order reinsertion dispatcher: 2000 episodes
# 14.76 W+IV, 4000 episodes 14.57; held-out agreement 86.5% and 88.0%).
pretrain:
  expert: reinsert_6
  n_episodes: 4000
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 20  # mappo_n4.yaml: 30
  batch_size: 1024
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
  # DAgger: the clone drives (500 episodes a round), the expert labels, clone again on everything.
  # Without these rounds: clone 14.35 W+IV, 14.32 after MAPPO; with 2: 14.21, 14.24; with 4: 14.23, 14.25.
  dagger_rounds: 2
  dagger_episodes: 500
  dagger_epochs: 8  # mappo_n4.yaml: 10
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
  hidden_sizes: [512, 512, 512]
  actor_agent_id: true  # the shuttle's one-hot id appended to its observation
  activation: relu
  seed: 0
  # The clone's fits dominate the run: both cores. Two threads make the fits differ in the last digits
  # between runs (two runs' first clone: 90.45% and 90.50% agreement); 1 thread gives bit-identical runs.
  torch_threads: 2
  checkpoint_every: 20  # every 20k env steps; update_000020.pt is the clone with its warmed-up critic
