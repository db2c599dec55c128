# brax's own environments (envs/brax_env.py: BraxConfig): env=brax env.env_name=inverted_pendulum
defaults:
  - _brax_defaults
