"""The command line: ``mpi08 <verb>`` (:mod:`.main`) and one module per verb.

What the verbs share (error boundary, exit codes, option flags) is in :mod:`._common`;
the node verbs (``playback``, ``visual_hull``) start through :mod:`mpi08_ros.ros.session`.
"""
