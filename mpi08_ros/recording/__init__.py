"""MCAP recording: the one writer used by both ``convert`` and the node's ``record``."""
