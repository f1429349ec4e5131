# ADP for the 8-shuttle fleet of the fleet_n8 task (20x20): the fleet_n4 recipe (configs/adp_fleet_n4.yaml) on
# the larger grid, every knob the same; validated on this task's episodes from the same seed block (7,000,000).
# Run: masp train --config configs/adp_fleet_n8.yaml; 45 minutes on 2 cores shared with two other jobs.
# Results: docs/experiments.md, "A learned value (ADP)": this run kept no value; the _seed1 run ships.
extends: adp_fleet_n4.yaml
env:
  task: fleet_n8  # 8 shuttles, 20x20, ~48 Poisson requests; driven as the planners drive it
