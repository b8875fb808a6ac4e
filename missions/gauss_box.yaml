name: Stop-only baseline at the box
description: The older Gauss behaviour stops at the box and waits; it never arrives (a baseline).
tree: gauss
waypoints: [[0, 2]]
world: worlds/box.yaml
params: {time_limit: 30}
