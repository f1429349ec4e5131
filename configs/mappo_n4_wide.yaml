# configs/mappo_n4.yaml with a wider, deeper actor (and critic) that also sees the shuttle's id, so it
# knows where "home" is. Fitted for 10 epochs on 400k joint steps of the N = 4 cloning data, [512, 512, 512]
# matches the expert's actions 1 point more often held out than [256, 256] (benchmarks/clone_capacity.py),
# the id adds 0.3; each epoch costs about 3x, so the fits run 20 and 8 epochs instead of 30 and 10.
# Measured (60 minutes on 2 cores; 200 seeded episodes, benchmarks/fleet_experiment.py): the clone fits 95%
# of its labels (90% with [256, 256]) yet drives no better: clone 14.28, MAPPO 14.27 W+IV, against 14.21
# and 14.24 for mappo_n4.yaml and 14.33 for the insertion dispatcher. On 1000 episodes MAPPO 14.45, against
# 14.32 for mappo_n4.yaml and 14.39 for the dispatcher.
extends: mappo_n4.yaml
pretrain:
  epochs: 20
  dagger_epochs: 8
mappo:
  hidden_sizes: [512, 512, 512]
  actor_agent_id: true  # the shuttle's one-hot id appended to its observation
