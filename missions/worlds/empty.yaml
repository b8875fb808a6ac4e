description: An empty floor.
obstacles: []
