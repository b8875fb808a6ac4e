name: Turn criteria, box on the right
description: The box sits right of the path; the rover avoids to the left.
tree: aroa
waypoints: [[0, 2]]
world: worlds/box_right.yaml
