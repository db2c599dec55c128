# Panda reach among obstacles: scene envs/panda/scenes/stick.yaml (see envs/panda/reach.py: SCENE_ENVS)
defaults:
  - _panda_stick_defaults
