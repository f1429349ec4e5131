# The 4-shuttle fleet every N = 4 config trains and is scored on (configs/mappo_n4*.yaml, ippo_n4*.yaml
# extend it): a 10x10 grid, stop actions, the team's service reward. A config that extends it
# overrides single keys (the pure-RL ones the reward, the turn-action ones action_mode).
#
# Demand: 4 requests at t = 0, then Poisson(0.4) per step for 100 steps (~44 requests). Measured with
# the cheapest-insertion dispatcher (20 seeds): 100% served, mean load 0.83 passengers per shuttle,
# W 5.9, IV 8.7, episodes end at ~115 steps: busy, not overwhelmed. The 200-step limit clears the
# demand with margin for a learned policy; whatever is still waiting or onboard then is counted as
# unserved in the report.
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
  # Offsets as (ahead, right) of each shuttle's heading, the frame its turn actions live in. In grid
  # axes, MAPPO from scratch (paper reward, 700k steps, turn actions) drove its passengers around: IV 35
  # against 8.5 for the dispatcher; this frame learns about 3x faster per env step.
  observation_frame: heading
  # Hold, home, one of the 4 onboard drop-offs or one of the 6 nearest pickups. Every planner drives
  # the same episodes this way as with turns; a clone of one fits far better: with turn actions the
  # clone's steering errors compound (measured, 300 episodes + 4 DAgger rounds of the reinsertion
  # dispatcher: clone 15.35 W+IV with turns, 14.97 with stops).
  action_mode: stop
  max_waiting_observed: 6  # ~2.4 requests wait on average; 6 nearest covers the busy moments
  max_onboard_observed: 4  # = capacity: every onboard passenger is visible
  action_masks: true  # IPPO drops them (SB3 has no masking); the observation stays the same
  stay_action: true
  guidance: "off"  # planners drive with guidance off: every method sees the same dynamics
  # The objective itself, shared by the fleet: -0.1 per passenger per step waiting or riding. From
  # scratch this reward collapses a fleet to "stay" (one shuttle's move gets too little credit); from
  # a cloned actor with a warmed-up critic it does not.
  reward: service
  reward_sharing: team
