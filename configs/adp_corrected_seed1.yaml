# configs/adp_corrected.yaml trained again from other seeds (its training episodes, the net's initialisation,
# the replay's sampling and the exploration), on the same validation block: how much of the gain is one run.
# Run: masp train --config configs/adp_corrected_seed1.yaml; 21 minutes on 2 cores shared with two other jobs.
# Results and history: docs/experiments.md, "A learned value (ADP)".
extends: adp_corrected.yaml
adp:
  train_seed: 21_000_000
  seed: 1
