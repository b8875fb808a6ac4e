description: The thesis's avoidance test, a 0.3 x 0.2 m box at (0, 1) on the way to (0, 2).
obstacles:
  - {type: box, center: [0.0, 1.0], size: [0.30, 0.20], height: 0.30}
