"""The built-in simulator of the rover, its camera and its world."""
