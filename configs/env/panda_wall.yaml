# Panda reach among obstacles: scene envs/panda/scenes/wall.yaml (see envs/panda/reach.py: SCENE_ENVS)
defaults:
  - _panda_wall_defaults
