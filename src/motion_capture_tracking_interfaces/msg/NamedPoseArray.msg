# The motion-capture stream on /poses: every tracked rigid body of one frame.

# stamp: time of the frame (ROS time); frame_id: 'world'.
std_msgs/Header header
NamedPose[] poses
