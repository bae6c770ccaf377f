"""Torch modules of PRISE. Nothing here knows about Lightning, files or environments."""
