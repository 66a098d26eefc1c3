# Status of one Crazyflie, on /<name>/status.

# Supervisor bits of supervisor_info.
uint16 SUPERVISOR_INFO_CAN_BE_ARMED=1
uint16 SUPERVISOR_INFO_IS_ARMED=2
uint16 SUPERVISOR_INFO_AUTO_ARM=4
uint16 SUPERVISOR_INFO_CAN_FLY=8
uint16 SUPERVISOR_INFO_IS_FLYING=16
uint16 SUPERVISOR_INFO_IS_TUMBLED=32
uint16 SUPERVISOR_INFO_IS_LOCKED=64

# Power-management states of pm_state.
uint8 PM_STATE_BATTERY=0
uint8 PM_STATE_CHARGING=1
uint8 PM_STATE_CHARGED=2
uint8 PM_STATE_LOW_POWER=3
uint8 PM_STATE_SHUTDOWN=4

# stamp: time of the status (ROS time).
std_msgs/Header header
# SUPERVISOR_INFO_* bits.
uint16 supervisor_info
# Battery voltage, V.
float32 battery_voltage
# PM_STATE_*.
uint8 pm_state
# Radio link quality (received signal strength), -dBm.
uint8 rssi
# Radio packet counters since the last status.
uint32 num_rx_broadcast
uint32 num_tx_broadcast
uint32 num_rx_unicast
uint32 num_tx_unicast
# Round-trip latency of unicast packets, ms.
uint16 latency_unicast
