# configs/mappo_n4.yaml trained again from other seeds (its expert's episodes, the actor's initialisation,
# the MAPPO rollouts): how much of MAPPO's edge over the dispatcher is the recipe and how much one run.
# Run: masp train --config configs/mappo_n4_seed1.yaml; 28 minutes on 2 cores.
# Results: README.md, "On 1000 episodes"; history: docs/experiments.md, "N = 4: 1000 episodes and a second run".
extends: mappo_n4.yaml
pretrain:
  seed: 20000
mappo:
  seed: 1
