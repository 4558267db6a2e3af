# Result of matching a feature map against the model library (VISTA phase 3).
# When matched is false, reason says why; the other fields are empty or zero.

std_msgs/Header header
bool matched
string reason
# "acquisition" (exhaustive) or "tracking" (seeded by the filter's prediction).
string mode

string model_id
float64 score
string runner_up_model_id
float64 runner_up_score
CandidateScore[] candidates

# Pose of the model body frame in header.frame_id with its covariance
# (row-major 6x6 over x, y, z, rotation about x, y, z).
geometry_msgs/PoseWithCovariance pose
# All poses equivalent under the model's symmetry (includes pose).
geometry_msgs/Pose[] equivalent_poses

Correspondence[] correspondences
FeaturePoint[] feature_points
# Verification against the raw range points.
float64 inlier_fraction
float64 rms_residual_m
# Processing time of the match [s].
float64 processing_time_s
