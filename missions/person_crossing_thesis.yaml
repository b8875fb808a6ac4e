name: Person crossing (thesis)
description: The thesis's dynamic-obstacle test - someone walks across the path 1.8 m ahead at 0.6 m/s; the rover stops, sees them gone and resumes without avoiding (the thesis passed 10 of 10).
tree: aroa
waypoints: [[0, 3.5]]
world: worlds/person_crossing_thesis.yaml
