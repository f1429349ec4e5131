"""Stable-Baselines3 glue the SB3 learners share (GAIL -> PPO and IPPO): ``policy`` (a saved SB3 PPO model
behind the policy contract) and ``ppo_settings`` (SB3's PPO hyper-parameters, read off a config)."""
