"""The built-in demo take: a small synthetic MPI08 take in the real file formats.

:mod:`.synthetic` generates it, :mod:`.writers` writes the MPI08 file formats (the inverse of
the dataset readers) and :mod:`.cache` writes the take once to the user's cache directory.
"""
