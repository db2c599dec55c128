# Two poles whose positions vary per episode (observed): one on each side of the gripper's home.
floor: true
obstacles:
  - {type: box, center: [[0.35, 0.65], [0.15, 0.35], 0.60], size: [0.05, 0.05, 1.20]}
  - {type: box, center: [[0.35, 0.65], [-0.35, -0.15], 0.60], size: [0.05, 0.05, 1.20]}
