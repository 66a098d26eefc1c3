# One tracked rigid body of the motion-capture stream.

# Rigid-body name (a robot's name, e.g. 'cf0').
string name
# Pose in the world frame: position in metres, orientation as a unit quaternion.
geometry_msgs/Pose pose
