description: The thesis's dynamic-obstacle test. A person (a 0.4 m cylinder, 1.7 m tall) walks across the path 1.8 m ahead of the start at 0.6 m/s, reaching it as the rover comes within stopping range.
obstacles:
  - type: cylinder
    center: [-1.6, 1.8]
    radius: 0.20
    height: 1.70
    motion: {waypoints: [[1.8, 1.8]], speed: 0.6, start: 2.5}
