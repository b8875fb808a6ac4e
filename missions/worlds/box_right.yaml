description: Turn criteria, a box right of the path.
obstacles:
  - {type: box, center: [0.10, 1.0], size: [0.30, 0.20], height: 0.30}
