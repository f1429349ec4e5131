# configs/mappo_n4.yaml trained again from other seeds (its expert's episodes, the actor's initialisation,
# the MAPPO rollouts): how much of MAPPO's edge over the dispatcher is the recipe and how much one run.
extends: mappo_n4.yaml
pretrain:
  seed: 20000
mappo:
  seed: 1
