# Score of one library model against a feature map.

string model_id
# Match score in [0, 1]: higher is better.
float64 score
uint32 matched_surfaces
float64 inlier_fraction
