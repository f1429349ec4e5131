# configs/mappo_n4.yaml with its rollout on the fleet's batched array face (mappo.env_backend: core): the same
# recipe, seeds and updates, for the side by side with the shipped model (its figure's CI, the wall seconds).
# Run: masp train --config configs/mappo_n4_batched.yaml; 31 minutes on 2 cores, 27 of them the warm start
# (docs/training.md, "The rollout on the array core": 14.23 W+IV, level with the shipped model).
extends: mappo_n4.yaml
mappo:
  env_backend: core
