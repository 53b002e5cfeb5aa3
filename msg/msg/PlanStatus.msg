# Outcome of a global planning request (error codes in the manner of Nav2's ComputePathToPose).
uint16 NONE=0
uint16 UNKNOWN=200
uint16 INVALID_INPUT=201               # an input message was rejected (error_msg names the field)
uint16 START_OUTSIDE_MAP=202
uint16 GOAL_OUTSIDE_MAP=203
uint16 START_OCCUPIED=204
uint16 GOAL_OCCUPIED=205
uint16 TIMEOUT=206
uint16 NO_VALID_PATH=207
uint16 CANCELED=208

std_msgs/Header header
uint16 error_code                      # NONE on success
string error_msg
float64 planning_time_s
uint64 expansions
TrackStatus[] tracks                   # every radar track the plan assumed: age and uncertainty
