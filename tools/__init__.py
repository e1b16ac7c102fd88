"""Repository tools (not installed): the layer table and the docs generator."""
