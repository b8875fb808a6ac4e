"""AROA behaviours: py_trees leaves with typed ports; drivers and parameters are injected."""
