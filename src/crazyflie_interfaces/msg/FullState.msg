# Full-state setpoint of one Crazyflie, on /<name>/cmd_full_state: position, orientation,
# velocity, body rates and acceleration, for trajectory tracking with feed-forward.

# stamp: time the setpoint was issued (ROS time); frame_id: 'world'.
std_msgs/Header header
# Position (m) and orientation (unit quaternion) in the world frame.
geometry_msgs/Pose pose
# Linear velocity (m/s, world frame) and angular velocity (rad/s).
geometry_msgs/Twist twist
# Linear acceleration, m/s^2, world frame.
geometry_msgs/Vector3 acc
