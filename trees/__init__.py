"""Behaviour trees in BehaviorTree.CPP XML."""
