# MAPPO from scratch on the env of configs/mappo_n4.yaml, with the reward that learns from scratch:
# the paper's event reward paid to the shuttle that makes the pickup / drop-off (0.2 + speed bonus per
# pickup, 0.15 + bonus per drop-off, 0.01 per step left at the end). The fleet's own objective (the
# "service" reward shared by the team) gave one shuttle's move a tiny, noisy credit and the fleet
# collapsed to "stay" (2.7% served). This is the pure-RL comparison with IPPO (configs/ippo_n4.yaml,
# same reward, same env, same 700k env steps).
# Measured (200 episodes): 22.7 W+IV with stop actions, 17.3 with turn actions (the same config without
# action_mode); IPPO 21.6 and 17.1. From scratch, stop actions learn slower: random stop choices
# flip between targets, and the event reward comes rarely.
#
# Probes (150k env steps, 30 eval episodes): gamma 0.99 / lambda 0.95 (a trip is 10-20 steps; 0.97 /
# 0.8 was too short to tie a move to its drop-off); entropy 0.01; 5 epochs at lr 1e-3 learned as fast
# per env step as 10 epochs at 5e-4 or 1e-3 and runs ~1.6x faster (updates, not env steps, dominate).
extends: env/fleet_n4.yaml
trainer: mappo
env:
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
