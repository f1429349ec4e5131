# configs/rllib_n4.yaml's RLlib PPO for the 2 shuttles of the fleet_n2 task (~22 requests, the same 0.1
# per shuttle per step as N = 4), 200k env steps.
# Run: masp train --config configs/rllib_n2.yaml; about 10 minutes on 2 cores at the N = 4 rate (not timed).
# Evaluate: masp evaluate --task fleet_n2 --methods rllib:runs/rllib_n2,dispatch; results: docs/rllib.md.
extends: rllib_n4.yaml
env:
  task: fleet_n2
rllib:
  total_timesteps: 200_000
  checkpoint_every: 20
