# A drone's flight in one trial, on /<drone>/flight: published at least every status_period of
# sim time while the drone flies a trial, and once when its flight is over. The referee flags
# a trial invalid when a flying drone's statuses pause longer than its stall_limit (the drone
# process stopped responding).

uint8 PHASE_TAKEOFF=0
uint8 PHASE_CRUISE=1
uint8 PHASE_LANDING=2
uint8 PHASE_DONE=3

# stamp: the drone's sim time; frame_id: 'world'.
std_msgs/Header header
string session_id
uint32 trial_id
# PHASE_*.
uint8 phase
