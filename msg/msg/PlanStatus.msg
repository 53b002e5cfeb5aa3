# Outcome of a global planning request. Codes 0 and 200-208 are Nav2's ComputePathToPose
# numbers with their meaning (INVALID_PLANNER 201 and TF_ERROR 202 do not occur here); codes of
# this project's own start at 900.
uint16 NONE=0
uint16 UNKNOWN=200
uint16 START_OUTSIDE_MAP=203
uint16 GOAL_OUTSIDE_MAP=204
uint16 START_OCCUPIED=205
uint16 GOAL_OCCUPIED=206
uint16 TIMEOUT=207
uint16 NO_VALID_PATH=208
uint16 INVALID_INPUT=900               # an input message was rejected (error_msg names the field)
uint16 CANCELED=901                    # superseded by a newer request

std_msgs/Header header
uint16 error_code                      # NONE on success
string error_msg
float64 planning_time_s
uint64 expansions
TrackStatus[] tracks                   # every radar track the plan assumed: age and uncertainty
