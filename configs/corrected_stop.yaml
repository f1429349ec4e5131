# One shuttle in the corrected env (the `corrected` task) with stop actions (the env steers to the chosen stop):
# BC, then DAgger rounds, of rolling-horizon exact re-planning (re-planned each step: a Markov expert), by
# MAPPO's cloner on a fleet of one; its 20 updates only warm up the critic, so the actor is the clone.
# Run: masp train --config configs/corrected_stop.yaml; 16 minutes on 2 cores beside another run.
# Results: README.md, "Results"; history: docs/experiments.md, "Stop actions: a clone of rolling-horizon re-planning".
trainer: mappo
env:
  task: corrected  # docs/tasks.md
  action_mode: stop
  action_masks: true
pretrain:
  expert: rolling_exact
  n_episodes: 4000
  noise: 0.2  # DART: 20% of executed actions random, labels the expert's
  epochs: 30
  batch_size: 512
  learning_rate: 1.0e-3
  anneal_lr: true
  workers: 2
  dagger_rounds: 6  # the clone drives, the expert labels, clone again on everything
  dagger_episodes: 300
  dagger_epochs: 10
mappo:
  total_timesteps: 20_000  # 20 updates of 8 x 125 steps: the critic's warm-up alone
  n_envs: 8
  n_steps: 125
  critic_warmup_updates: 20
  critic_input: agent_specific
  hidden_sizes: [256, 256]
  activation: relu
  seed: 0
  torch_threads: 1
  checkpoint_every: 20
