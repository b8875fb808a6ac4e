name: U circuit from a waypoints file
tree: aroa
waypoints_file: u_circuit.txt
world: worlds/empty.yaml
