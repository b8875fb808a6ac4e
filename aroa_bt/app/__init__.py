"""The application on top of the drivers and the behaviours: the mission, the tree loader, the rig
of drivers, the runner and its snapshot, and the views and commands. Nothing below imports it."""
