# Omni-base movement primitives (envs/omni/primitive.py); every key of PrimitiveConfig can be
# overridden as env.<key>=...
defaults:
  - _omni_primitive_defaults
