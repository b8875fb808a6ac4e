name: Box avoidance
description: The thesis's avoidance test; the new waypoint must lie clear of the box (beyond |x| = 0.35 m).
tree: aroa
waypoints: [[0, 2]]
rover: {driver: sim}
camera: {driver: sim}
world: worlds/box.yaml
