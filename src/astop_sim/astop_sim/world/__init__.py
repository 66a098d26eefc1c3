"""The PyBullet world as a Crazyswarm2 server: the node and its ROS-free parts."""
