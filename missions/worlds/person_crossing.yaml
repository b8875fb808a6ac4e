description: A person (a 0.4 m cylinder, 1.7 m tall) walks across the path at 0.8 m/s.
obstacles:
  - type: cylinder
    center: [-1.6, 1.3]
    radius: 0.20
    height: 1.70
    motion: {waypoints: [[1.8, 1.3]], speed: 0.8, start: 3.0}
