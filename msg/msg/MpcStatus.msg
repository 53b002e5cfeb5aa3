# Outcome of one MPC update.
uint8 MODE_NORMAL=0
uint8 MODE_STALL=1
uint8 MODE_FALLBACK=2
uint8 MODE_GOAL_REACHED=3
uint8 MODE_HOLD=4

std_msgs/Header header
uint32 candidates
uint32 feasible_count
float64 best_cost
float64 min_margin
uint8 mode                             # MODE_*
float64 solve_time_s
string reason                          # why the update is degraded (empty when normal)
TrackStatus[] tracks                   # every radar track the update assumed: age and uncertainty
builtin_interfaces/Time state_stamp      # stamp of the odometry the update flew from (zero: none, or stamped at zero)
builtin_interfaces/Time reference_stamp  # header stamp of the reference path it followed (zero: none, or stamped at zero)
bool uncertainty_uncovered             # no rollout was certified for every position the uncertain radars may reach: the command holds for their predicted positions only (or is a fallback)
