"""stable-baselines3 integration: the VecEnv adapter of the native vector env, saved models
as policies, and their deterministic action in one lean forward pass.

Imports nothing from stable-baselines3 or torch until a function needs it.
"""
