"""A testing kit for AROA trees: a manual clock, mock drivers and helpers to tick a tree."""
