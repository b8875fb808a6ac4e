name: Under the table
description: A table top at 0.70 m is above the envelope; the rover drives under it without stopping.
tree: aroa
waypoints: [[0, 2]]
world: worlds/table.yaml
