"""mjxrl: massively parallel robot learning and planning on MuJoCo MJX and JAX.

The application: commands (`python -m mjxrl.train`, `evaluate`, `export`, `plan`, `navigate`,
`plot`), run directories (`mjxrl.runs`, whose `load_policy(DIR)` gives a trained run's policy) and
reports, on top of `robots` (models, kinematics, collision, path metrics), `envs`, `agents` and
`planners`. Importing it has no side effects and needs no jax (`mjxrl.numpy_policy` runs exported
policies with NumPy alone); programs that use the library call `mjxrl.runtime.configure()` first.
"""
