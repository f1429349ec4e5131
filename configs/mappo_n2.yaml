# configs/mappo_n4.yaml's recipe for 2 shuttles on the 10x10 grid: 2 requests at t = 0, then Poisson(0.2)
# per step for 100 steps (~22 requests, the same 0.1 per shuttle per step as N = 4).
# Run: masp train --config configs/mappo_n2.yaml; 15 minutes on 2 cores.
# Results: README.md, "Fleet sizes"; history: docs/experiments.md, "N = 2 and N = 8".
extends: mappo_n4.yaml
env:
  task: fleet_n2
