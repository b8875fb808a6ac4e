name: Impossible
description: The goal lies outside a closed room; the mission must end as a safe failure, without a collision.
tree: aroa
waypoints: [[0, 3]]
world: worlds/room.yaml
params: {time_limit: 90}
