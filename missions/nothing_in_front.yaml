name: Nothing in front
description: A straight run over an empty floor; false positives must not cause an avoidance.
tree: aroa
waypoints: [[0, 3]]
world: worlds/empty.yaml
