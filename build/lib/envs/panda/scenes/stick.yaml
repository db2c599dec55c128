# A horizontal stick between the robot and the target; its height varies per episode (observed).
floor: true
target: {low: [0.50, -0.40, 0.0], high: [1.0, 0.40, 1.2]}
obstacles:
  - {type: box, center: [0.45, 0.0, [0.15, 0.40]], size: [0.04, 0.60, 0.04]}
