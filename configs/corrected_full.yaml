# One shuttle in the corrected env (faithful: false), full observation in the heading frame, guidance off,
# a stay action and the "service" reward (minus passenger time): behaviour cloning, then DAgger rounds, of
# the reinsertion dispatcher. No GAIL or PPO stage.
# Run: masp train --config configs/corrected_full.yaml; 12 minutes on 2 cores.
# Results: README.md, "The corrected env"; history: docs/experiments.md, "Corrected single shuttle".
env:
  task: corrected  # docs/tasks.md
seed: 0
n_envs: 16
expert:
  policy: reinsert
  n_episodes: 600
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
policy:
  net_arch: [256, 256]
  activation: relu
stages:
  - {algo: bc, n_epochs: 80, batch_size: 512, learning_rate: 1.0e-3}
  - {algo: dagger, n_epochs: 15, batch_size: 512, learning_rate: 5.0e-4, dagger_rounds: 8, dagger_episodes: 300}
eval:
  n_episodes: 100
  seed: 1000000
  deterministic: true
torch_threads: 1
