# One scene-surface to model-surface pairing of a model match.

uint32 scene_surface_id
string model_surface_id
# RMS point-to-model-surface residual of that scene surface's points [m].
float64 residual_m
