name: Obstacle appears
description: A box slides in front of the driving rover; measures the time from the first frame that shows it to STOP.
tree: aroa
waypoints: [[0, 2.5]]
world: worlds/appears.yaml
