# All radar tracks known at header.stamp (an empty array means: no radar known).
std_msgs/Header header
RadarTrack[] tracks
