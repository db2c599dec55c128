# The thesis' safety table (panda-arm-rl-vs-planners-thesis, Tables 5.4 and 5.5): rho_find over
# configurations x runs and rho_collide over configurations, per scene and algorithm.
#   python -m mjxrl.reproduce table=safety [scale=gpu|cpu|smoke] [time_limit=SECONDS]
# Cells: every env x algo x row x seed. Each row is a set of overrides named in the table; cells that
# differ only in seed and the env's traceable keys (the scene among them) train as one program
# (mjxrl.program): at the gpu scale one per algorithm and row (the rows' networks differ).
paper: safety                     # the figures beside ours (mjxrl.papers.THESIS_SAFETY)
envs: [panda, panda_cuboid, panda_pole, panda_wall, panda_stick, panda_poles]
algos: [sac, td3]
seeds: [0, 1, 2]
rows:
  thesis: [env.collision_reward=-1000, network=thesis]   # its reward and collision penalty, its networks
  ours: [env.clearance_obs=true, env.shaping=10]          # observed clearances, progress shaping, collision reward = the boost
scales:
  gpu:
    train: [algo.num_envs=128, algo.total_steps=1000000, algo.buffer_size=500000, algo.batch_size=1024,
            algo.grad_updates_per_step=4, algo.num_chunks=10, eval_episodes=256]
    protocol: {n_configs: 500, repeats: 10, safety_configs: 1000, batch: 5000}
  cpu:                            # under an hour on two cores: every scene, SAC, both rows, one seed: one program
    # of 12 lanes. Both rows train the thesis' networks (its update costs a fifth of the default network's)
    # with 64 arms: SAC's cost a step here is its 4 updates per step of all arms, so 64 arms buy twice the
    # env steps of 32 in the same time (3,540 against 1,690 a second for the 12 lanes); 750 k steps a cell
    # is what the single pole needed (found one cell at a time, benchmarks/README.md).
    train: [algo.num_envs=64, algo.total_steps=750000, algo.num_chunks=15, eval_episodes=64]
    protocol: {n_configs: 100, repeats: 4, safety_configs: 200, batch: 1000}
    algos: [sac]
    seeds: [0]
    rows:
      thesis: [env.collision_reward=-1000, network=thesis]
      ours: [env.clearance_obs=true, env.shaping=10, network=thesis]
  smoke:
    train: [algo.num_envs=4, algo.total_steps=200, algo.num_chunks=2, algo.learning_starts=0,
            algo.batch_size=16, algo.buffer_size=400, algo.grad_updates_per_step=1, eval_episodes=4]
    protocol: {n_configs: 3, repeats: 2, safety_configs: 4, batch: 64}
    envs: [panda, panda_cuboid]
    algos: [sac]
    seeds: [0, 1]
