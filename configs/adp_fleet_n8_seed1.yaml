# configs/adp_fleet_n8.yaml trained again from other seeds (its training episodes, the net's initialisation,
# the replay's sampling and the exploration), on the same validation block: how much of the gain is one run.
# Run: masp train --config configs/adp_fleet_n8_seed1.yaml; 47 minutes on 2 cores shared with two other jobs.
# Results: docs/experiments.md, "A learned value (ADP)"; its model ships as adp:pretrained:fleet_n8.
extends: adp_fleet_n8.yaml
adp:
  train_seed: 21_000_000
  seed: 1
