# The MPC's command for the next control period. Rates are in the ENU map frame:
# heading_rate_rad_s > 0 turns counter-clockwise seen from above (towards north from east).
uint8 MODE_NORMAL=0
uint8 MODE_STALL=1
uint8 MODE_FALLBACK=2

builtin_interfaces/Time stamp
float64 heading_rate_rad_s             # yaw rate [rad/s], ENU sign
float64 climb_rate_m_s                 # vertical speed [m/s], up positive
float64 ground_speed_m_s               # horizontal ground speed [m/s]
bool feasible                          # false: no rollout kept every radar below threshold
float64 min_margin                     # min (eta - M) over the commanded rollout's horizon
uint8 mode                             # MODE_*
