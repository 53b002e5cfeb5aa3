# All radar tracks known at header.stamp. An empty array is rejected by the nodes unless their
# parameter accept_empty_track_array is true (then it means: no radar known).
std_msgs/Header header
RadarTrack[] tracks
