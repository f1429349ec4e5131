# ADP for one shuttle on the corrected task: each step's candidate plans are the exact re-plan of the present
# requests (rolling_exact's solver) and the 6 insertion orders, scored by cost plus a learned value of where and
# when the shuttle's route ends; fitted by n-step TD on its own decisions (replay, a target net).
# Run: masp train --config configs/adp_corrected.yaml; 23 minutes on 2 cores shared with two other jobs.
# Results and history: docs/experiments.md, "A learned value (ADP)"; adp:pretrained:corrected.
extends: adp_fleet_n4.yaml
env:
  task: corrected  # the paper's demand with its quirks fixed (6 requests, ~50 steps); driven as the planners drive it
adp:
  exact_plan: true  # with the value at zero: rolling_exact re-planning every step
  episodes: 4000  # episodes are short (~50 decisions): more of them for the same replay turnover
  val_episodes: 200
  eval_every: 500
