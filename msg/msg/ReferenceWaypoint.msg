# One point of the reference path, map frame.
geometry_msgs/Point position           # x, y [m]; z = altitude ASL [m]
float64 altitude_asl_m                 # altitude above sea level [m]
float64 eta_s                          # estimated time of arrival [s, node clock]
float64 detection_margin               # eta - M at the ETA with sigma_max
