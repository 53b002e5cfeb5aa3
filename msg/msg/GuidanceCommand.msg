# The MPC's command for the next control period. Rates are in the ENU map frame:
# heading_rate_rad_s > 0 turns counter-clockwise seen from above (towards north from east).
uint8 MODE_NORMAL=0                    # the best feasible rollout
uint8 MODE_STALL=1                     # stall recovery (no progress along the path)
uint8 MODE_FALLBACK=2                  # no feasible rollout: the least-detectable terrain-safe one
uint8 MODE_GOAL_REACHED=3              # at the goal: a terrain-checked holding manoeuvre
uint8 MODE_HOLD=4                      # no (fresh) state or no path yet: a terrain-checked hold

builtin_interfaces/Time stamp
float64 heading_rate_rad_s             # yaw rate [rad/s], ENU sign
float64 climb_rate_m_s                 # vertical speed [m/s], up positive
float64 ground_speed_m_s               # horizontal ground speed [m/s]
bool feasible                          # false: no rollout kept every radar below threshold
float64 min_margin                     # min (eta - M) over the commanded rollout's horizon
uint8 mode                             # MODE_*
builtin_interfaces/Time valid_until    # not to be flown after this (stamp + 1.5 control periods)
