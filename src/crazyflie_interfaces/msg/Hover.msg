# Hover setpoint of one Crazyflie, on /<name>/cmd_hover: body-frame velocity at a height.

# stamp: time the setpoint was issued (ROS time).
std_msgs/Header header
# Velocity in the body's yaw frame, m/s.
float32 vx
float32 vy
# Yaw rate, deg/s.
float32 yaw_rate
# Height above the ground, m.
float32 z_distance
