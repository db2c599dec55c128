# Panda reach among obstacles: scene envs/panda/scenes/pole.yaml (see envs/panda/reach.py: SCENE_ENVS)
defaults:
  - _panda_pole_defaults
