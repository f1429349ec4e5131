# ADP for the 8-shuttle fleet of the fleet_n8 task (20x20): the fleet_n4 recipe (configs/adp_fleet_n4.yaml) on
# the larger grid, every knob the same; its own validation block is the same seeds of this task.
# Run: masp train --config configs/adp_fleet_n8.yaml; minutes on 2 cores: see docs/experiments.md.
# Results and history: docs/experiments.md, "A learned value (ADP)"; adp:pretrained:fleet_n8.
extends: adp_fleet_n4.yaml
env:
  task: fleet_n8  # 8 shuttles, 20x20, ~48 Poisson requests; driven as the planners drive it
