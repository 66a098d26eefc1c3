# Something the PyBullet world did that bears on the validity of the trial under way, on
# /sim_events (sim-only; the referee reads it).

# A robot's client was more than max_client_lag of sim time late with what it owes (the next
# setpoint, or the command after notify_setpoints_stop): the simulation was held for it.
uint8 CLIENT_LATE=0
# ... and it did not come within client_wait of wall time: the world went on without it.
uint8 CLIENT_LOST=1
# The commander watchdog fired: low-level setpoints stopped without notify_setpoints_stop
# (the robot levelled off, or its motors were cut).
uint8 WATCHDOG=2
# Setpoints dropped because they belong to an earlier trial: stamped before the robot's last
# reset or notify_setpoints_stop, or sent after a reset before the next take-off.
uint8 STALE_SETPOINTS=3
# Setpoints refused because they came from a publisher that is not the robot's client in this
# session (a world in a session takes <name>/cmd_* only from the node named <name>).
uint8 FOREIGN_SETPOINTS=4
# The world was reset (/reset_world).
uint8 RESET=5

# stamp: sim time of the event; frame_id: 'world'.
std_msgs/Header header
# The world's session (its session_id parameter).
string session_id
uint8 kind
# The robot concerned ('' for RESET of every robot).
string robot
# STALE_SETPOINTS, FOREIGN_SETPOINTS: how many since the previous event of that kind and robot.
uint32 count
# CLIENT_LATE, CLIENT_LOST: wall time the simulation was held, s.
float64 held
