# MAPPO from scratch (no warm start) for the 4-shuttle fleet of the fleet_n4 task, on the paper's
# event reward paid to the shuttle that makes the pickup or drop-off: the pure-RL comparison with IPPO
# (configs/ippo_n4.yaml: same env, reward and 700k env steps); with env.action_mode: turn, the turn-action run.
# Run: masp train --config configs/mappo_n4_scratch.yaml; not timed here.
# Results: README.md, "Fleet results (N = 4"; history: docs/experiments.md, "N = 4: from scratch, and IPPO".
trainer: mappo
env:
  task: fleet_n4
  reward: paper
  reward_sharing: individual
mappo:
  total_timesteps: 700_000
  n_envs: 8
  n_steps: 125
  n_epochs: 5
  n_minibatches: 4
  clip_coef: 0.2
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  critic_input: agent_specific
  ent_coef: 0.01
  hidden_sizes: [128, 128]
  seed: 0
  torch_threads: 1
  checkpoint_every: 100
