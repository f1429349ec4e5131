# configs/mappo_n4_batched.yaml on a short budget: the warm start cut to 1000 noisy reinsert_6 episodes, 20 epochs
# and no DAgger (the planner's labels and the clone's fits are most of the full recipe), then 150k MAPPO steps on
# 32 copies of the array core. A quick run, not the shipped model's recipe: 14.72 W+IV on fleet_n4's 200 table
# episodes, +0.49 (+0.33 .. +0.65) behind mappo:pretrained:fleet_n4 (docs/training.md, "The rollout on the array core").
# Run: masp train --config configs/mappo_n4_short.yaml; 4.3 minutes on 2 cores.
extends: mappo_n4_batched.yaml
pretrain:
  n_episodes: 1000
  epochs: 20
  dagger_rounds: 0
mappo:
  total_timesteps: 150_000
  n_envs: 32
  n_steps: 32
