# A trial announcement on /trial: which drones play, in which seats, with which policies.
# Drones not listed sit the trial out on the ground.

# stamp: sim time of the announcement; frame_id: 'world'.
std_msgs/Header header
uint32 trial_id
# Random id of the session (cross-play run) the trial belongs to; nodes of another session
# ignore it ('' outside a session).
string session_id
# Fingerprint of the graph the trial is played on (sha256 of its canonical form, hex).
string graph_fingerprint
# drones[i] plays seat seats[i] with the policy policy_ids[i]; an empty policy id means
# "the drone's only policy".
string[] drones
uint8[] seats
string[] policy_ids
# Sim time budget of the trial, seconds: drones not done by then are scored as timed out.
float64 timeout
