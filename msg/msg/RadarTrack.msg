# One ground radar track. Frame: `map` (REP-103 ENU, metres; origin = centre of the DEM's
# south-west cell, see docs/MODEL.md). SI units.
string id                              # stable identifier of the radar
builtin_interfaces/Time stamp          # time of the observation
geometry_msgs/Point position           # ground position [m]; z is ignored (terrain gives it)
geometry_msgs/Vector3 velocity         # ground velocity [m/s]; z is ignored
float64 antenna_height_agl_m           # antenna height above ground h_R [m]
float64 max_range_m                    # range gate R_max [m]; 0 = the node's configured value
float64 sigma_ref_m2                   # calibration RCS [m^2]; 0 = the node's configured value
float64[9] position_covariance         # row-major 3x3 over (x, y, z) [m^2] (as in geometry_msgs/PoseWithCovariance); all zero = exact
float64[9] velocity_covariance         # row-major 3x3 [m^2/s^2]; all zero = exact
float64 max_speed_m_s                  # the radar's maximum ground speed [m/s]; 0 = the node's radar_max_speed_m_s
