# Per-link clearance of the telerobot against range-derived occupancy and
# against itself, in header.frame_id (the robot base frame).

std_msgs/Header header
LinkClearance[] links
LinkClearance[] self_collisions
bool stop
float64 min_clearance_m
string closest_link
float64 warning_margin_m
float64 stop_margin_m
uint32 occupied_voxels
bool unknown_as_occupied
