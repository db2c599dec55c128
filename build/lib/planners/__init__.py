"""Classical planners on the robots' models, beside the envs (neither imports the other).

Three families, one module each:
- `planners.sampling`: batched joint-space RRT, RRT-Connect, PRM and Lazy PRM for the Panda on the
  shared collision model (`robots.collision`);
- `planners.grid_vi` (with `planners.maps`): value iteration on an occupancy grid over the omni
  base's eight movement primitives;
- `planners.tmp_rl`: task-motion planning with R-learning (clingo task planner, grid-VI motion costs).
"""
