# Clearance of one robot link, from obstacle_avoidance.

uint8 STATUS_CLEAR=0
uint8 STATUS_WARNING=1
uint8 STATUS_STOP=2
uint8 STATUS_COLLISION=3

string link_name
uint8 status
# Minimum distance to occupied space (or to the other link for self
# collision) [m]; +inf when nothing is within the query radius.
float64 distance_m
geometry_msgs/Point point_on_link
geometry_msgs/Point point_on_obstacle
# "occupancy", "unknown" (unknown space treated as occupied), or the name of
# the other link for self collision.
string obstacle
bool self_collision
