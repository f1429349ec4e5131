# RLlib's multi-agent PPO (one policy shared by the shuttles, action masks honoured, a critic on the global
# state beside the shuttle's observation) for the fleet_n4 task, from scratch, with the PPO settings of
# configs/mappo_n4_scratch.yaml (1000 env steps = 4000 shuttle samples per update, 4 minibatches, 5 epochs).
# Run: masp train --config configs/rllib_n4.yaml [--address auto]; about 35 minutes on 2 busy cores.
# Evaluate: masp evaluate --task fleet_n4 --methods rllib:runs/rllib_n4,dispatch; results: docs/rllib.md.
trainer: rllib
env:
  task: fleet_n4
rllib:
  total_timesteps: 700_000
  num_env_runners: 2  # one per core here; on a cluster, as many as it has cores to spare (docs/rllib.md)
  num_envs_per_env_runner: 4  # 2 runners x 4 = the 8 env copies of MAPPO
  train_batch_size: 1000
  minibatch_size: 1000
  num_epochs: 5
  lr: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  clip_coef: 0.2
  ent_coef: 0.01
  hidden_sizes: [128, 128]
  seed: 0
  checkpoint_every: 50  # every 50k env steps
