# configs/corrected_stop.yaml trained again from other seeds (its expert's episodes and the actor's
# initialisation): is its W+IV the recipe's or one run's?
# Run: masp train --config configs/corrected_stop_seed1.yaml; 16 minutes on 2 cores beside another run.
# Results: docs/experiments.md, "Stop actions: a clone of rolling-horizon re-planning".
extends: corrected_stop.yaml
pretrain:
  seed: 20000
mappo:
  seed: 1
