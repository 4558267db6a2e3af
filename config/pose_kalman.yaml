# pose_kalman: relative pose and motion filter (ERIM 1988 section 2, Table 1 outputs).
# Every parameter with its default. SI units and radians; units are in the names.
pose_kalman:
  ros__parameters:
    # Reference frame of the state and of every output (header.frame_id); measurements in another frame
    # are rejected and counted. Default scanner_optical_frame.
    reference_frame: scanner_optical_frame
    # Target body frame (odometry child_frame_id, TF child). Default target.
    target_frame: target
    # Publication rate of the predicted state [Hz]. Default 50. Range [0.001, 1000].
    publish_rate_hz: 50.0
    # Also subscribe to matching/match for the model's symmetry-equivalent poses. Default true.
    use_equivalent_poses: true
    # With use_equivalent_poses: how long a matching/pose message waits for the matching/match of the
    # same stamp before it is used alone [s]. Default 0.1. Range [0, 1].
    match_wait_s: 0.1
    # Publish TF reference_frame -> target_frame. Default true.
    publish_tf: true
    # constant_velocity (open space) or clohessy_wiltshire (orbital). Default constant_velocity.
    process_model: constant_velocity
    # Mean motion of the chaser's circular orbit [rad/s] (clohessy_wiltshire only). Default 0.0011313
    # (400 km altitude). Range [0, 0.01].
    mean_motion_radps: 0.0011313
    # LVLH-from-reference rotation as roll, pitch, yaw [rad] (R = Rz Ry Rx); LVLH x radial out,
    # y along-track, z orbit normal; the chaser holds this attitude in LVLH. Default identity.
    lvlh_from_reference_rpy_rad: [0.0, 0.0, 0.0]
    # Rotation from the reference frame to the roll/pitch/yaw body axes (x forward, y left, z up), URDF
    # rpy [rad]. Default [-pi/2, 0, -pi/2] (optical frame -> scanner_link).
    body_from_reference_rpy_rad: [-1.5707963267948966, 0.0, -1.5707963267948966]
    # Unmodelled relative acceleration along the line of sight, white, filter frame [m/s^2/sqrt(Hz)]. Default 0.02
    # (glideslope braking up to the docking demo's 0.107 m/s^2 at 100 m without a range-rate lag beyond
    # Table 1; lateral velocity noise ~3 mm/s). Range (0, 10].
    linear_accel_noise_mps2_per_sqrt_hz: 0.02
    # Unmodelled relative acceleration across the line of sight (the target's direction from the filter
    # origin) [m/s^2/sqrt(Hz)]; linear_accel_noise_mps2_per_sqrt_hz applies along it (braking is along the
    # line of sight). Sets the lateral velocity noise, hence the bearing rate (Table 1: 0.003 deg/s, 0.26 mm/s
    # at 5 m). Default 1e-3. Range (0, 10].
    lateral_accel_noise_mps2_per_sqrt_hz: 1.0e-3
    # Unmodelled angular acceleration, white, isotropic [rad/s^2/sqrt(Hz)]. Default 1e-4 (torque-free
    # target: only the precession of unequal inertias; Table 1's 0.01 deg/s attitude rate with ~0.04 deg
    # single-frame attitude noise needs <= 1.3e-4). Range (0, 10].
    angular_accel_noise_radps2_per_sqrt_hz: 1.0e-4
    # Angular acceleration noise while a track has not converged (the linear noise is then isotropic at
    # linear_accel_noise_mps2_per_sqrt_hz): the matcher's first frames of a track can be biased well beyond
    # their covariance, and the rate and velocity learnt from them are forgotten quickly. Default 1e-3.
    # Range (0, 10].
    initial_angular_accel_noise_radps2_per_sqrt_hz: 1.0e-3
    # 1-sigma of a measurement's effective time within its frame [s]: the surfaces of a pose are scanned
    # at different instants of the raster, so the filter adds measurement_time_sigma_s^2 * a a^T to each
    # measurement's rotation covariance (a: the predicted attitude rate in the filter frame [rad/s]).
    # Default 0.026 (0.09 s scan of the 10 Hz scanner, uniform: 0.09/sqrt(12)). 0 disables. Range [0, 1].
    measurement_time_sigma_s: 0.026
    # Initial 1-sigma of the relative velocity per axis [m/s]. Default 3 (Table 1 range rate up to
    # +/-20 ft/s = 6.1 m/s at 2 sigma: a fast first approach is not gated away). Range (0, 100].
    initial_velocity_sigma_mps: 3.0
    # Initial 1-sigma of the angular rate per axis [rad/s]. Default 0.1. Range (0, 10].
    initial_angular_rate_sigma_radps: 0.1
    # Mahalanobis gate (squared distance, chi-square 6 dof); 22.458 is p = 0.999. Range (0, 1e9].
    mahalanobis_gate_chi2: 22.458
    # Factor on every measurement covariance (variance), for a sensor known to be over-/under-confident.
    # Default 1. Range [1e-3, 1e6].
    measurement_covariance_scale: 1.0
    # Adaptive measurement noise: every adaptive_noise_window measurements (accepted and gated) the median
    # squared Mahalanobis distance is compared with the chi-square(6) median 5.35; off by more than x1.5,
    # the covariance scale is multiplied by the ratio, within [1, max_adaptive_noise_scale]. Robust to a
    # consistently overconfident matcher; sporadic outliers stay gated. Default true.
    adaptive_measurement_noise: true
    # Measurements per adaptation step. Default 20. Range [5, 1000].
    adaptive_noise_window: 20
    # Largest adaptive variance scale (100 = sigma x 10). Default 100. Range [1, 1e6].
    max_adaptive_noise_scale: 100.0
    # Non-rotating chaser frame (REP-105 odom) the filter runs in when TF platform_frame -> reference_frame
    # is available (the platform's roll/pitch/yaw then is not target motion). Empty: never stabilise.
    # Default odom.
    platform_frame: odom
    # Extrapolation allowed past the newest platform TF sample [s]; beyond, attitude counts as missing.
    # Default 0.3. Range [0, 5].
    attitude_max_extrapolation_s: 0.3
    # Floor for zero/negative/tiny position variances of a measurement [m^2] (counted). Default 1e-8.
    min_position_variance_m2: 1.0e-8
    # Floor for zero/negative/tiny rotation variances of a measurement [rad^2] (counted). Default 1e-10.
    min_rotation_variance_rad2: 1.0e-10
    # A measurement whose position 1-sigma exceeds this in every direction carries no information: it is
    # rejected and counted (rejected.uninformative_covariance, WARN) and does not keep the track alive; so
    # is a full pose whose attitude 1-sigma exceeds pi rad in every direction [m]. Default 1000 (10x the
    # 100 m docking approach; the matcher's coarse centroid at 100 m is ~1 m). Range (0, 1e6].
    max_measurement_std_m: 1000.0
    # Late measurements up to this much older than the newest are re-filtered in stamp order; older ones
    # are rejected and counted [s]. 0 disables. Default 1.0. Range [0, 60].
    history_s: 1.0
    # Status "coasting" after this long without an accepted measurement [s]. Default 0.5.
    # Range (0, reinit_timeout_s].
    coasting_after_s: 0.5
    # Status "lost" (outputs not published) and re-initialisation on the next measurement after this long
    # without an accepted measurement [s]. Default 5.0. Range (0, 3600].
    reinit_timeout_s: 5.0
    # Outlier stamps: a measurement stamped more than reinit_timeout_s after the newest accepted one, or
    # more than max(history_s, reinit_timeout_s) before the newest, while the track is not lost (a zero,
    # future or stale stamp) is rejected and counted (rejected.stamp_jump), unless this many consecutive
    # ones agree on a new time line (a clock reset, a restarted source): the track is then re-initialised
    # on them once (reinitialised.stamp_jump, WARN). 1 = no protection. Default 3. Range [1, 100].
    stamp_jump_confirmations: 3
    # Status "initialising" until this many measurements were accepted since (re)initialisation.
    # Default 3. Range [1, 1000].
    tracking_after_measurements: 3
    # Convergence: status stays initialising until, after tracking_after_measurements, the filter's 1-sigma
    # of the relative velocity is at most this on every axis [m/s] (the data, not the prior, determine it).
    # Default 0.06 (2% of initial_velocity_sigma_mps). Range (0, 100].
    converged_velocity_sigma_mps: 0.06
    # ... and, once the attitude is measured, the 1-sigma of the body rate on every axis [rad/s]. Default 5e-3
    # (0.29 deg/s, 5% of initial_angular_rate_sigma_radps). Range (0, 10].
    converged_angular_rate_sigma_radps: 5.0e-3
    # ... and the last this many accepted full-pose measurements had innovations (squared Mahalanobis
    # distance) within converged_innovation_chi2: the state agrees with the data, not only a small
    # covariance; until then the initial angular noise lets the rate forget the start-up frames. 0 disables.
    # A lone measurement rejected by the gate (an outlier frame) does not break the run; two in a row do.
    # Default 30 (3 s at 10 Hz: the time 0.04 deg frames need to give the rate to 0.01 deg/s per axis,
    # sqrt(12) sigma_a / (sqrt(N) T) = 0.01 deg/s at T = 2.7 s). Range [0, 1000].
    converged_consistent_measurements: 30
    # Chi-square 6 dof bound of those innovations; 16.812 is p = 0.99. Range (0, 1e9].
    converged_innovation_chi2: 16.812
    # Re-acquisition after this many consecutive gated measurements: a fresh track started from them
    # replaces the current one when it accepts all of them. 0 disables. Default 5. Range 0 or [2, 1000].
    reacquire_after_gated: 5
    # Gate of position-only (centroid, rotation variance >= 1e3 rad^2) measurements, chi-square 3 dof;
    # 16.266 is p = 0.999. Range (0, 1e9].
    position_only_gate_chi2: 16.266
