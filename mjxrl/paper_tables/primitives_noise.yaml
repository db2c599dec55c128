# An experiment beside the primitives table (mjxrl/paper_tables/primitives.yaml), its no_payload row with
# the policy's exploration mended. At 32 M steps the two failing 25 cm primitives are a bang-bang limit
# cycle whose means lie at 1.5-2.0 (past the env's clip at 1, where every sample acts alike and the
# surrogate has no gradient), and one shared noise vector (std 0.03) has shrunk for all eight
# (benchmarks/README.md, the primitives on the GPU). On the CPU, the four 25 cm moves alone
# (benchmarks/primitive_study.py): the state-dependent noise removes the cycle (success 1.000, 0.7 cm),
# the bounds loss alone does not (0.000); the primitives table now trains with it.
#   python -m mjxrl.reproduce table=primitives_noise [rows=explore] [time_limit=SECONDS]
# Each row is its own program (they differ in the algorithm's settings), three seeds each.
paper: primitives
envs: [omni_primitive]
algos: [ppo]
seeds: [0, 1, 2]
rows:
  explore: [env.precision_c=0.03, env.start_noise=0.02, algo.state_dependent_std=true, algo.entropy_coef=0.001,
            algo.bound_coef=0.01]
  bound_entropy: [env.precision_c=0.03, env.start_noise=0.02, algo.entropy_coef=0.001, algo.bound_coef=0.01]
  state_std: [env.precision_c=0.03, env.start_noise=0.02, algo.state_dependent_std=true]
  state_std_entropy: [env.precision_c=0.03, env.start_noise=0.02, algo.state_dependent_std=true, algo.entropy_coef=0.001]
scales:
  gpu:                            # the primitives table's gpu settings, 16 M steps a cell (about 270 s a row on an H200)
    train: [algo.num_envs=2048, algo.unroll_length=10, algo.num_minibatches=8, algo.update_epochs=4, algo.desired_kl=0.01,
            algo.total_steps=16000000, algo.num_chunks=20, algo.discount=0.97, eval_episodes=1024]
    protocol: {runs: 100}
  smoke:
    train: [algo.num_envs=8, algo.unroll_length=10, algo.num_minibatches=2, algo.update_epochs=1,
            algo.total_steps=160, algo.num_chunks=2, eval_episodes=8]
    protocol: {runs: 4}
    seeds: [0]
