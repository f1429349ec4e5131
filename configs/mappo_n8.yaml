# configs/mappo_n4.yaml's recipe for 8 shuttles on a 20x20 grid: 8 requests at t = 0, then Poisson(0.4)
# per step for 100 steps (~48 requests, trips twice as long), a 250-step limit, and 1500 cloned episodes
# (about the samples N = 4 clones from).
# Run: masp train --config configs/mappo_n8.yaml; 24 minutes on 2 cores.
# Results: README.md, "Fleet sizes"; history: docs/experiments.md, "N = 2 and N = 8".
extends: mappo_n4.yaml
env:
  task: fleet_n8
pretrain:
  n_episodes: 1500
  dagger_episodes: 200
