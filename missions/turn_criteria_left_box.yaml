name: Turn criteria, box on the left
description: The box sits left of the path; the rover avoids to the right.
tree: aroa
waypoints: [[0, 2]]
world: worlds/box_left.yaml
