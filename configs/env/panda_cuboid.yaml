# Panda reach among obstacles: scene envs/panda/scenes/cuboid.yaml (see envs/panda/reach.py: SCENE_ENVS)
defaults:
  - _panda_cuboid_defaults
