# Panda reach among obstacles: scene envs/panda/scenes/poles.yaml (see envs/panda/reach.py: SCENE_ENVS)
defaults:
  - _panda_poles_defaults
