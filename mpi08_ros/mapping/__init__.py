"""Pure mapping from dataset objects to ROS 2 messages (no node, no clock).

``messages`` builds message objects; ``cdr`` serialises them deterministically;
``stream`` turns a whole take into the ordered, serialised messages that the
playback node publishes and the recorder writes.
"""
