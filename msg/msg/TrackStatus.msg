# What a node assumes of one radar track when it reports a status.
string id                              # the track's id
float64 age_s                          # node time minus the observation stamp [s]
float64 uncertainty_radius_m           # the radar may be anywhere this close to its prediction [m]
