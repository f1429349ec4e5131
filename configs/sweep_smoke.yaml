# The smallest real sweep, for the tests and a first try: MAPPO at two actor learning rates x 2 seeds on the
# 2-shuttle fleet of configs/mappo_n2.yaml, 500 env steps each from scratch (no warm start), each model scored
# with the evaluator on 2 seeded episodes beside the dispatcher. One thread per trial, so that a trial's
# numbers equal `masp train` + `masp evaluate` of its config (tests/test_sweep.py checks it).
# Run: masp sweep --config configs/sweep_smoke.yaml --out results/sweep_smoke; under a minute on 2 cores.
# Results: results.csv (4 rows), settings.csv, mean_service.png; Tune's state in runs/sweeps/sweep_smoke/.
base: mappo_n2
overrides:  # every trial: a few updates of an untrained actor
  pretrain: null
  mappo.total_timesteps: 500
  mappo.n_envs: 1
  mappo.n_steps: 100
  mappo.critic_warmup_updates: 0
  mappo.bc_coef: 0.0  # no clone to keep the actor near
  mappo.torch_threads: 1  # bit-identical reruns
  mappo.checkpoint_every: 0
grid:
  mappo.actor_lr: [1.0e-4, 1.0e-3]
seeds: [0, 1]
evaluation:
  episodes: 2
  seed: 1_000_000
  methods: [dispatch]
metric: mean_service
mode: min
resources_per_trial: {cpu: 1}
