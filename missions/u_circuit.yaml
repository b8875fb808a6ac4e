name: U circuit
description: The thesis's path-planning test, two 90 degree turns, nothing in the way.
tree: aroa
waypoints: [[0, 2], [1, 2], [1, 0]]
start: {x: 0, y: 0, heading: 0}
rover: {driver: sim}
camera: {driver: sim}
world: worlds/empty.yaml
