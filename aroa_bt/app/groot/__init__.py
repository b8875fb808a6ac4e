"""The running tree as BehaviorTree.CPP 4 tools see it: Groot2's live protocol and ``.btlog`` files.

``model`` gives every node the ``_uid`` BehaviorTree.CPP would (depth first from 1, subtrees
expanded) and writes the tree XML its tools read; ``tracker`` turns py_trees statuses into
BehaviorTree.CPP's; ``publisher`` serves them over ZeroMQ like ``Groot2Publisher``; ``btlog`` writes
them like ``FileLogger2``.
"""
