# model_matching node parameters (nodes/model_matching/src/params.rs: MatchParams). Every value below is
# the default; units are in the names (SI, radians).
model_matching:
  ros__parameters:
    # Directory of the model library (*.yaml in fts_models format), relative to the working directory.
    model_directory: config/models
    # Model ids to match against; empty = every model in the directory.
    model_ids: []
    # Scene surfaces with fewer pixels are ignored.
    min_surface_pixels: 12
    # At most this many scene surfaces (largest first) enter the interpretation tree (<= 16).
    max_scene_surfaces: 8
    # Minimum scene surfaces matched to model faces for a hypothesis.
    min_matched_surfaces: 2
    # Tolerance on angles between normals/axes beyond their measured uncertainty [rad] (4 deg).
    normal_angle_tolerance_rad: 0.07
    # Tolerance on centroid-to-plane distance ranges and offsets [m].
    distance_tolerance_m: 0.08
    # A scene surface may be at most this factor larger than its model face (>= 1).
    area_tolerance_factor: 1.3
    # Relative tolerance on cylinder and sphere radii [0..1].
    radius_tolerance_factor: 0.25
    # A scene roof edge must be a model edge of the same convexity.
    use_edge_constraints: true
    # Complete interpretations evaluated per model.
    max_hypotheses_per_model: 512
    # Interpretation-tree nodes expanded per model (worst-case guard).
    max_tree_nodes_per_model: 20000
    # Hypotheses per model screened by a quick verification of screening_samples pixels (best feature
    # rank first); the screening picks which are verified in full.
    screened_hypotheses_per_model: 48
    screening_samples: 160
    # Acquisition: starts over a full turn about a rotation the matched surfaces leave free (a strut
    # whose end fittings were not segmented), each verified on the range points; 1 = off, at most 360.
    free_rotation_starts: 16
    # Hypotheses per model verified in full against the range points.
    verified_hypotheses_per_model: 8
    # Gauss-Newton iterations of the feature-level pose refinement, [1, 100].
    refinement_iterations: 10
    # Floors on the 1-sigma uncertainty of scene normals [rad] and offsets/points [m] used by the fit.
    min_normal_sigma_rad: 0.002
    min_offset_sigma_m: 0.003
    # Refine the pose by point-to-plane least squares on the verified range points.
    refine_with_range_points: true
    # Approximate range pixels ray cast per verified hypothesis.
    verification_samples: 1500
    # Inlier tolerance: range_tolerance_m + range_tolerance_fraction * range [m].
    range_tolerance_m: 0.05
    range_tolerance_fraction: 0.002
    # Weight of a predicted surface without a return relative to a see-through violation [0..1].
    missing_return_weight: 0.5
    # Minimum score [0..1] and inlier fraction [0..1] of the best model for a match.
    min_score: 0.5
    min_inlier_fraction: 0.5
    # Tracking gates around the predicted pose: normal angle [rad] and plane distance [m].
    tracking_angle_gate_rad: 0.15
    tracking_distance_gate_m: 0.3
    # Fall back to acquisition when tracking fails.
    tracking_fallback_to_acquisition: true
    # Predictions older than this are ignored [s].
    tracking_max_prediction_age_s: 2.0
    # Poses closer than this are one hypothesis / one symmetric copy [rad], [m].
    duplicate_pose_angle_rad: 0.05
    duplicate_pose_distance_m: 0.1
    # Minimum angle of a feature-point triangle in the three-point construction [rad].
    min_triangle_angle_rad: 0.05
    # Honest pose covariance: the point-fit information (robust noise scale) counts
    # N / point_fit_correlation_samples independent range samples (errors are correlated over patches),
    # plus a model-error floor added per axis: position pose_position_floor_m +
    # pose_position_floor_fraction * range [m], attitude [rad]. Calibrated on the simulated scenarios
    # after the scan-motion de-skew (single-frame NEES median 3.8-6.4); the floors are 0 because the
    # simulated target is the model: set them to a real target's model mismatch.
    point_fit_correlation_samples: 1.0
    pose_position_floor_m: 0.0
    pose_position_floor_fraction: 0.0
    pose_attitude_floor_rad: 0.0
    # Acquisition (no prediction, nothing to de-skew the scan with): each velocity component of the
    # target relative to the scanner taken uniform in +- this [m/s], its scan-motion pose error added to
    # the covariance (tracking de-skews with the prediction's velocity instead). >= 0, 0 = off.
    acquisition_max_relative_speed_m_s: 0.7
    # Coarse centroid measurement of an unresolved target when no model matches (long-range
    # acquisition; published as matched=false, mode=centroid, rotation variance 1e6: docs/architecture.md).
    coarse:
      min_pixels: 1                   # fewest pixels in the target blob, >= 1
      max_extent_m: 30.0              # larger blobs are scene structure, not a target [m], (0, 1e4]
      max_angular_extent_rad: 0.05    # larger blobs are resolved (model matching's) [rad], (0, pi]
      range_gap_fraction: 0.02        # neighbours join a blob within max(gap_min, fraction * range), [0, 1]
      range_gap_min_m: 1.0            # [m], [0, 1e4]
