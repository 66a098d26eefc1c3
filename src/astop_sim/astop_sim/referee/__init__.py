"""The referee: its ROS-free scoring core and its node."""
