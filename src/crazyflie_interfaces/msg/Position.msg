# Position setpoint of one Crazyflie, on /<name>/cmd_position (Crazyswarm2's low-level
# position command). The firmware's position controller tracks the latest one; setpoints must
# keep coming (the commander watchdog) until notify_setpoints_stop.

# stamp: time the setpoint was issued (ROS time); frame_id: 'world'.
std_msgs/Header header
# Target position in the world frame, metres.
float32 x
float32 y
float32 z
# Target yaw, passed to the firmware as is (its position setpoint takes degrees); send 0.
float32 yaw
