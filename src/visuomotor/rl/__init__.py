"""Reinforcement learning on the visuomotor environments: AORLD expert-bounded TD3/DDPG (thesis ch. 3)."""
