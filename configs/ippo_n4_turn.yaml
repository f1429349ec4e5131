# configs/ippo_n4.yaml with the paper's turn actions (forward, left, right, stay): the IPPO baseline beside
# configs/mappo_n4_turn.yaml.
# Run: masp train --config configs/ippo_n4_turn.yaml; not timed here.
# Results: README.md, "Fleet results (N = 4"; history: docs/experiments.md, "N = 4: from scratch, and IPPO".
extends: ippo_n4.yaml
env:
  action_mode: turn
