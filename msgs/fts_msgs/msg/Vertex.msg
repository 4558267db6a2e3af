# A point where three or more surfaces meet.

uint32 id
geometry_msgs/Point position
# Row-major 3x3 covariance of position [m^2].
float64[9] position_covariance
uint32[] surface_ids
uint32[] edge_ids
