# python -m mjxrl.train [key=value ...]; the defaults of env/* and algo/* live in their config
# dataclasses (envs/panda/reach.py: ReachConfig, agents/sac.py: SACConfig).
defaults:
  - env: panda
  - algo: sac
  - _self_

seed: 0
eval_seed: 1000003
eval_episodes: 256
network: default
checkpoint_every: 5
keep_checkpoints: 2
seeds: 1
resume: false
devices: "1"

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
