"""The operator console: watch and steer a mission from a browser on a laptop or a phone."""
