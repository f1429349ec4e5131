# configs/adp_fleet_n4.yaml trained again from other seeds (its training episodes, the net's initialisation,
# the replay's sampling and the exploration), on the same validation block: how much of the gain is one run.
# Run: masp train --config configs/adp_fleet_n4_seed1.yaml; 25 minutes on 2 cores (shared).
# Results and history: docs/experiments.md, "A learned value (ADP)".
extends: adp_fleet_n4.yaml
adp:
  train_seed: 21_000_000
  seed: 1
