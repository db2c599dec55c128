# One cuboid beside the arm's reach (the thesis' first safety experiment).
# Coordinates in metres, the robot's base at the origin, the gripper at home near (0.55, 0, 0.52).
floor: true
obstacles:
  - {type: box, center: [0.45, 0.28, 0.25], size: [0.14, 0.14, 0.30]}
