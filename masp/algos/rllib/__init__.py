"""RLlib's multi-agent PPO on the shuttle fleet (``masp train`` with ``trainer: rllib``).

``config`` (the ``rllib:`` section) and ``policy`` (the exported actor that ``masp evaluate`` plays as
``rllib:PATH``) need torch only; ``module`` and ``trainer`` need the ``rllib`` extra and are imported
only by a training run.
"""
