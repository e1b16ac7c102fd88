"""Pure mapping between dataset objects and ROS 2 messages (no node, no clock).

``build`` makes message objects from a take; ``cdr`` serialises them deterministically;
``take_stream`` turns a whole take into the ordered, serialised messages that the
playback node publishes and the recorder writes; ``read`` turns received messages back
into arrays (what a tracker does); ``names``, ``topics`` and ``stamps`` are the stream's
naming, QoS roles and stamp rule; ``description`` is ``mpi08/take_info`` and ``info``.
"""
