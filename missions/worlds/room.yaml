description: A closed 2 x 2 m room around the start; the goal lies outside it.
obstacles:
  - {type: box, center: [0.0, 1.0], size: [2.2, 0.1], height: 0.5}
  - {type: box, center: [0.0, -1.0], size: [2.2, 0.1], height: 0.5}
  - {type: box, center: [1.0, 0.0], size: [0.1, 2.2], height: 0.5}
  - {type: box, center: [-1.0, 0.0], size: [0.1, 2.2], height: 0.5}
