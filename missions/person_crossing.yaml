name: Person crossing
description: Someone walks across the path; the rover stops, sees them gone and resumes without avoiding.
tree: aroa
waypoints: [[0, 2.5]]
world: worlds/person_crossing.yaml
