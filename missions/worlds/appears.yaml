description: A box slides in front of the rover while it drives (reaction time).
obstacles:
  - type: box
    center: [1.2, 1.4]
    size: [0.40, 0.20]
    height: 0.40
    motion: {waypoints: [[0.0, 1.4]], speed: 2.0, start: 6.0}
