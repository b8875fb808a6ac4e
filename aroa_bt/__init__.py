"""AROA-BT: the mission executive of the AROA rover as a py_trees behaviour tree."""

__version__ = "0.1.0"
