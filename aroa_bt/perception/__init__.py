"""Obstacle perception: depth image (or organized cloud) -> obstacle scan, per SPEC 6 and 7."""
