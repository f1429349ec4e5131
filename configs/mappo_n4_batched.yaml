# configs/mappo_n4.yaml with its rollout on the fleet's batched array face (mappo.env_backend: core): the same
# recipe, seeds and updates, for the side by side with the shipped model (its figure's CI, the wall seconds).
# Run: masp train --config configs/mappo_n4_batched.yaml; not timed yet (docs/training.md, "MAPPO and IPPO").
extends: mappo_n4.yaml
mappo:
  env_backend: core
