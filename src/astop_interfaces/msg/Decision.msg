# A drone's choice of goal location for one trial, published once on /<drone>/decision.

# stamp: sim time of the decision; frame_id: 'world' (frame of the waypoints).
std_msgs/Header header
# Trial this decision answers (Trial.trial_id) and its session (Trial.session_id).
uint32 trial_id
string session_id
# Drone name (its namespace).
string drone
# Learning algorithm of the policy: 'SP', 'OP', 'ASTOP' or 'RANDOM'.
string algorithm
# Identifier of the policy file the choice came from.
string policy_id
# Seat of the joint action this drone plays (index into the graph's agent start list).
uint8 seat
# Graph node id of the chosen goal location.
int32 location
# Graph node ids of the flight path, from the drone's start node to the goal, inclusive.
int32[] path
# The same path as positions in the world frame at flight height, metres.
geometry_msgs/Point[] waypoints
