# configs/mappo_n4.yaml's recipe for 8 shuttles on a 20x20 grid: 8 requests at t = 0, then Poisson(0.4)
# per step for 100 steps (~48 requests, trips twice as long), a 250-step limit, and 1500 cloned episodes
# (about the samples N = 4 clones from).
# Run: masp train --config configs/mappo_n8.yaml; 24 minutes on 2 cores.
# Results: README.md, "Fleet sizes"; history: docs/experiments.md, "N = 2 and N = 8".
extends: mappo_n4.yaml
env:
  n_shuttles: 8
  grid_size: 20
  start_cells: [[3, 3], [10, 3], [16, 3], [3, 10], [16, 10], [3, 16], [10, 16], [16, 16]]  # spread out
  initial_requests: 8
  max_cycles: 250
pretrain:
  n_episodes: 1500
  dagger_episodes: 200
