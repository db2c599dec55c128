# The thesis' smoothness grid (panda-arm-rl-vs-planners-thesis, Tables 5.1-5.3): rho_find, and
# rho_joint / rho_cartesian (the planners' path length over ours, on the configurations both solve)
# against our RRT and PRM, per algorithm, reward and max_speed.
#   python -m mjxrl.reproduce table=smoothness [scale=gpu|cpu|smoke] [time_limit=SECONDS]
# The reward and max_speed are traceable keys: every row of one algorithm trains in one program.
paper: smoothness                 # mjxrl.papers.THESIS_SMOOTHNESS
planners: [rrt, prm]
envs: [panda]
algos: [ppo, sac, td3, ddpg]
seeds: [0, 1, 2]
rows:
  const_0.1: [env.reward=const, env.max_speed=0.1]
  joint_0.1: [env.reward=joint, env.max_speed=0.1]
  cartes_0.1: [env.reward=cartes, env.max_speed=0.1]
  orient_0.1: [env.reward=orient, env.max_speed=0.1]
  const_0.2: [env.reward=const, env.max_speed=0.2]
  joint_0.2: [env.reward=joint, env.max_speed=0.2]
  cartes_0.2: [env.reward=cartes, env.max_speed=0.2]
  orient_0.2: [env.reward=orient, env.max_speed=0.2]
  const_1.0: [env.reward=const, env.max_speed=1.0]
  joint_1.0: [env.reward=joint, env.max_speed=1.0]
  cartes_1.0: [env.reward=cartes, env.max_speed=1.0]
  orient_1.0: [env.reward=orient, env.max_speed=1.0]
scales:
  gpu:
    train: [eval_episodes=256]
    algo_train:
      ppo: [algo.num_envs=2048, algo.total_steps=20000000, algo.num_chunks=10]
      sac: &off [algo.num_envs=128, algo.total_steps=1000000, algo.buffer_size=500000, algo.batch_size=1024,
                 algo.grad_updates_per_step=4, algo.num_chunks=10]
      td3: *off
      ddpg: *off
    protocol: {n_configs: 500, repeats: 10, safety_configs: 1000, batch: 5000}
  cpu:                            # about an hour on two cores: SAC at every reward and speed (the thesis'
                                  # rows and the same with our progress shaping, `_shaped`), 32 arms and
                                  # batches of 128 (half the cost of an update of 256, found one cell at a
                                  # time), 250 k steps a cell, the 1.0 rows 350 k and the shaped 0.1 rows
                                  # 64 arms and 500 k (three programs); PPO, TD3 and DDPG at const 0.2;
                                  # each program over two single-threaded host devices (1.7x a step)
    host_devices: 2
    train: [network=thesis, eval_episodes=64]
    algo_train:
      ppo: [algo.num_envs=64, algo.total_steps=1500000, algo.num_chunks=15]
      sac: [algo.num_envs=32, algo.total_steps=250000, algo.num_chunks=10, algo.batch_size=128]
      td3: &off_cpu [algo.num_envs=64, algo.total_steps=600000, algo.num_chunks=12]
      ddpg: *off_cpu
    protocol: {n_configs: 200, repeats: 5, safety_configs: 50, batch: 1000}
    seeds: [0]
    rows:
      const_0.1: [env.reward=const, env.max_speed=0.1]
      joint_0.1: [env.reward=joint, env.max_speed=0.1]
      cartes_0.1: [env.reward=cartes, env.max_speed=0.1]
      orient_0.1: [env.reward=orient, env.max_speed=0.1]
      const_0.2: [env.reward=const, env.max_speed=0.2]
      joint_0.2: [env.reward=joint, env.max_speed=0.2]
      cartes_0.2: [env.reward=cartes, env.max_speed=0.2]
      orient_0.2: [env.reward=orient, env.max_speed=0.2]
      const_1.0: [env.reward=const, env.max_speed=1.0, algo.total_steps=350000]
      joint_1.0: [env.reward=joint, env.max_speed=1.0, algo.total_steps=350000]
      cartes_1.0: [env.reward=cartes, env.max_speed=1.0, algo.total_steps=350000]
      orient_1.0: [env.reward=orient, env.max_speed=1.0, algo.total_steps=350000]
      const_0.1_shaped: [env.reward=const, env.max_speed=0.1, env.shaping=10,
                         algo.num_envs=64, algo.total_steps=500000]
      joint_0.1_shaped: [env.reward=joint, env.max_speed=0.1, env.shaping=10,
                         algo.num_envs=64, algo.total_steps=500000]
      cartes_0.1_shaped: [env.reward=cartes, env.max_speed=0.1, env.shaping=10,
                         algo.num_envs=64, algo.total_steps=500000]
      orient_0.1_shaped: [env.reward=orient, env.max_speed=0.1, env.shaping=10,
                         algo.num_envs=64, algo.total_steps=500000]
      const_0.2_shaped: [env.reward=const, env.max_speed=0.2, env.shaping=10]
      joint_0.2_shaped: [env.reward=joint, env.max_speed=0.2, env.shaping=10]
      cartes_0.2_shaped: [env.reward=cartes, env.max_speed=0.2, env.shaping=10]
      orient_0.2_shaped: [env.reward=orient, env.max_speed=0.2, env.shaping=10]
      const_1.0_shaped: [env.reward=const, env.max_speed=1.0, env.shaping=10, algo.total_steps=350000]
      joint_1.0_shaped: [env.reward=joint, env.max_speed=1.0, env.shaping=10, algo.total_steps=350000]
      cartes_1.0_shaped: [env.reward=cartes, env.max_speed=1.0, env.shaping=10, algo.total_steps=350000]
      orient_1.0_shaped: [env.reward=orient, env.max_speed=1.0, env.shaping=10, algo.total_steps=350000]
    algo_rows:
      ppo: [const_0.2, const_0.2_shaped]
      td3: [const_0.2, const_0.2_shaped]
      ddpg: [const_0.2, const_0.2_shaped]
  smoke:
    train: [algo.num_envs=4, algo.total_steps=200, algo.num_chunks=2, algo.learning_starts=0, algo.batch_size=16,
            algo.buffer_size=400, algo.grad_updates_per_step=1, eval_episodes=4]
    protocol: {n_configs: 3, repeats: 2, safety_configs: 4, batch: 64}
    algos: [sac]
    seeds: [0]
    rows:
      const_0.2: [env.reward=const, env.max_speed=0.2]
      joint_1.0: [env.reward=joint, env.max_speed=1.0]
