# configs/mappo_n4.yaml with a wider, deeper actor and critic ([512, 512, 512]) that also sees the shuttle's
# id (so it knows where "home" is); the fits run 20 and 8 epochs instead of 30 and 10 (each costs ~3x).
# Run: masp train --config configs/mappo_n4_wide.yaml; 60 minutes on 2 cores.
# Results and history: docs/experiments.md, "N = 4: a bigger actor".
extends: mappo_n4.yaml
pretrain:
  epochs: 20
  dagger_epochs: 8
mappo:
  hidden_sizes: [512, 512, 512]
  actor_agent_id: true  # the shuttle's one-hot id appended to its observation
