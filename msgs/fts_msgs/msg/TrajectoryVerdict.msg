# Answer to a trajectory_msgs/JointTrajectory check.

std_msgs/Header header
bool collision_free
# Time from the trajectory start of the first colliding sample [s]; -1 if none.
float64 first_collision_time_s
string first_colliding_link
string obstacle
float64 min_clearance_m
uint32 samples_checked
string reason
