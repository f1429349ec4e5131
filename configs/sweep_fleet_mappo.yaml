# MAPPO at N = 2, 4 and 8 shuttles x 3 seeds: the shipped recipes (configs/mappo_n2/n4/n8.yaml, warm start
# included) each trained with seeds 0, 1, 2 and scored on the fleet tasks' 200 seeded episodes beside the
# reinsertion planner they clone; mean_service.png shows W+IV against N with a 95% interval over the seeds.
# Run: masp sweep --config configs/sweep_fleet_mappo.yaml (docs/sweeps.md; --address auto on a cluster).
# Duration: 9 trials of 15 (N = 2), 28 (N = 4) and 24 (N = 8) minutes, the recipes' measured times on 2 cores,
# plus 1-2 minutes of evaluation each: about 3.5 hours on a 2-core machine (one trial at a time), about
# 30 minutes on a cluster with 9 free 2-CPU slots.
base: [mappo_n2, mappo_n4, mappo_n8]
# seeds set mappo.seed (the actor's initialisation, the rollouts); the clone's expert episodes stay the recipes'
seeds: [0, 1, 2]
evaluation:
  episodes: 200
  seed: 100_000  # the fleet tasks' table seeds (docs/tasks.md)
  methods: [reinsert_6]  # the planner each recipe clones: the same numbers in every trial of one N
metric: mean_service
mode: min
resources_per_trial: {cpu: 2}  # the recipes train on 2 threads and record the expert with 2 workers
max_failures: 1  # a trial lost with its node (on a cluster) is retried once
