# The docking quantities of the paper's Table 1, from the pose filter, each
# with its 1-sigma. Target position is that of the target body origin in the
# scanner optical frame (header.frame_id).
#
# Bearing: azimuth = atan2(x, z) (positive right), elevation = atan2(-y,
# sqrt(x^2 + z^2)) (positive up), matching ScanInfo's angular model.
# Attitude: scanner_from_target rotation R = Rz(yaw) * Ry(pitch) * Rx(roll)
# (intrinsic z-y'-x'', the aerospace 3-2-1 sequence) of the target body axes
# relative to the scanner body axes (x forward, y left, z up). Attitude rates
# are the target's angular velocity in its body frame [rad/s].

std_msgs/Header header
bool valid
# "initialising", "tracking", "coasting", "lost".
string status
float64 time_since_measurement_s

float64 range_m
float64 range_sigma_m
float64 range_rate_mps
float64 range_rate_sigma_mps

float64 azimuth_rad
float64 azimuth_sigma_rad
float64 elevation_rad
float64 elevation_sigma_rad
float64 azimuth_rate_radps
float64 azimuth_rate_sigma_radps
float64 elevation_rate_radps
float64 elevation_rate_sigma_radps

float64 roll_rad
float64 roll_sigma_rad
float64 pitch_rad
float64 pitch_sigma_rad
float64 yaw_rad
float64 yaw_sigma_rad
geometry_msgs/Vector3 attitude_rate_radps
geometry_msgs/Vector3 attitude_rate_sigma_radps
