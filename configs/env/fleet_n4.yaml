# The env alone of the 4-shuttle fleet that every N = 4 config trains and is scored on (mappo_n4*.yaml and
# ippo_n4*.yaml extend it, overriding single keys): a 10x10 grid, ~44 Poisson requests, stop actions, the
# team's service reward. Not a training config: planners are scored on it through the configs that extend it.
# Use: extends: env/fleet_n4.yaml; or masp evaluate --env-config configs/env/fleet_n4.yaml --methods dispatch
# History: docs/experiments.md, "The N = 4 env".
env:
  n_shuttles: 4
  grid_size: 10
  capacity: 4
  start_cells: [[2, 2], [7, 2], [2, 7], [7, 7]]  # one per quadrant, like the dispatcher's idle cells
  demand: poisson
  initial_requests: 4  # at t = 0, then Poisson(0.4) per step for 100 steps
  poisson_rate: 0.4
  poisson_horizon: 100
  max_cycles: 200  # what is still waiting or onboard then counts as unserved
  observation: full
  observation_frame: heading  # offsets as (ahead, right) of each shuttle's heading
  action_mode: stop  # hold, home, one of the onboard drop-offs or listed pickups; the env steers
  max_waiting_observed: 6  # the 6 nearest waiting requests
  max_onboard_observed: 4  # = capacity: every onboard passenger is visible
  action_masks: true  # IPPO drops them (SB3 has no masking); the observation stays the same
  stay_action: true
  guidance: "off"  # planners drive with guidance off: every method sees the same dynamics
  reward: service  # -0.1 per passenger per step waiting or riding
  reward_sharing: team
