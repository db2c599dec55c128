# A pole from the floor up to 1.2 m, next to the gripper's home position.
floor: true
obstacles:
  - {type: box, center: [0.55, 0.20, 0.60], size: [0.05, 0.05, 1.20]}
