# configs/paper.yaml at 1/5 of the steps (327,680, more of them in PPO), every other setting the same:
# the README's main job. One shuttle in the published env (faithful: true).
# Run: masp reproduce --quick   (or masp train --config configs/paper_quick.yaml); about 2 minutes of
# training on 2 cores, 3 for the whole reproduction.
# Results and history: docs/experiments.md, "Paper reproduction".
extends: paper.yaml
stages:
  - {algo: gail, timesteps: 16384, ent_coef: 0.02}
  - {algo: gail, timesteps: 16384, ent_coef: 0.01}
  - {algo: gail, timesteps: 32768, ent_coef: 0.001}
  - {algo: ppo, timesteps: 65536, ent_coef: 0.02}
  - {algo: ppo, timesteps: 65536, ent_coef: 0.01}
  - {algo: ppo, timesteps: 131072, ent_coef: 0.001}
