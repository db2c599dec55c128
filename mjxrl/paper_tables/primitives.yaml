# The navigation paper's Table 1 (hrl-omni-robot-navigation): the omni base's eight movement
# primitives, their mean distance and angle errors and successes, with and without a payload.
#   python -m mjxrl.reproduce table=primitives [scale=gpu|cpu|smoke] [time_limit=SECONDS]
# One goal-conditioned policy a row drives all eight primitives. The rows differ in the MJX model
# (the payload's mass and place), so each row is its own program; its seeds are one vmapped program.
# Task as trained: the paper's 10 actions of 1 s and its reward (c = 0.25) plus a narrow term for the
# last centimetres, and start offsets of up to 2 cm / 1.1 deg (as navigation starts them); beyond the
# paper, a cost of 2 a metre off the move's straight line each action (`env.path_cost`: the sideways
# 1 m moves swung 5.5 cm off it without, 2.7 cm at most with it; benchmarks/README.md "The primitives
# on the CPU, one cell at a time").
# PPO's noise is a function of the observation (`algo.state_dependent_std`): with one noise vector for
# every state the 25 cm moves fall into a limit cycle (benchmarks/primitive_study.py: success 0.000
# against 1.000 for the four 25 cm moves on the CPU, benchmarks/README.md "The 25 cm limit cycle on
# the CPU"). SAC learns the eight primitives from far fewer env steps (200 k: 800 / 800 runs within
# 2 cm, where PPO had 0.50 at 589 k; benchmarks/README.md "The primitives on the CPU"), so the cpu
# scale trains SAC.
paper: primitives                 # mjxrl.papers.NAVIGATION_TABLE1, means over the primitives
envs: [omni_primitive]
algos: [ppo]
seeds: [0, 1, 2]
rows:
  no_payload: [env.precision_c=0.03, env.start_noise=0.02, env.path_cost=2.0]
  payload: [env.precision_c=0.03, env.start_noise=0.02, env.path_cost=2.0, env.payload_mass=4.0, env.payload_x=0.10,
            env.payload_y=0.05]
  conditioned: [env.precision_c=0.03, env.start_noise=0.02, env.path_cost=2.0, env.payload_max=5.0]   # beyond the paper: 0-5 kg anywhere
scales:
  gpu:
    train: [eval_episodes=1024]
    algo_train:
      ppo: [algo.state_dependent_std=true, algo.num_envs=2048, algo.unroll_length=10, algo.num_minibatches=8,
            algo.update_epochs=4, algo.desired_kl=0.01, algo.total_steps=32000000, algo.num_chunks=40,
            algo.discount=0.97]
    protocol: {runs: 100}
  cpu:                            # one seed, SAC, the three rows: 24 minutes on two cores
    algos: [sac]
    train: [eval_episodes=64]
    algo_train:
      sac: [algo.num_envs=64, algo.grad_updates_per_step=4, algo.discount=0.97, algo.target_entropy=-6,
            algo.total_steps=400000, algo.num_chunks=20]
    protocol: {runs: 100}
    seeds: [0]
  smoke:
    train: [eval_episodes=8]
    algo_train:
      ppo: [algo.state_dependent_std=true, algo.num_envs=8, algo.unroll_length=10, algo.num_minibatches=2,
            algo.update_epochs=1, algo.total_steps=160, algo.num_chunks=2]
    protocol: {runs: 4}
    seeds: [0]
