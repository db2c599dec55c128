# DDPG: TD3's code with one critic, no target smoothing, no delay (agents/td3.py: DDPGConfig)
defaults:
  - _ddpg_defaults
