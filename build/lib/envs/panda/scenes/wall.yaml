# A wall 0.35 m high in front of the arm; the target is behind it and below its top edge.
floor: true
target: {low: [0.53, -0.30, 0.05], high: [0.85, 0.30, 0.33]}
obstacles:
  - {type: box, center: [0.47, 0.0, 0.175], size: [0.04, 0.70, 0.35]}
