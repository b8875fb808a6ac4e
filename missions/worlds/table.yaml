description: A table the rover passes under (top at 0.75 m), then a bar it cannot.
obstacles:
  - {type: box, center: [0.0, 1.0], size: [0.8, 0.6], height: 0.05, base: 0.70}
