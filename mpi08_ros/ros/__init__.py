"""The ROS glue every node shares.

It holds the parameters declared from the options, QoS profiles, the Fast DDS profile,
rclpy start-up and shutdown, a publisher of serialised bytes, and exact-time pairing of a
frame's messages. Nodes and commands import it, never each other.
"""
