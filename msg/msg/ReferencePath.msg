# The Risk-A* reference path, resampled by arc length.
std_msgs/Header header
ReferenceWaypoint[] waypoints
