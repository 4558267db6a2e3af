# Scenario for the scanner_driver simulator (format: nodes/scanner_driver/src/scenario.rs).
# Frames: positions and attitudes are in `odom` (x forward, y left, z up; base_link sits at its origin
# and only rotates; the scanner is at base_link (0.60, 0, 0.45) looking along +x). objects[0] is the
# target (truth odometry, labels = its face ids); later objects get label offsets after it.
# translation: linear {position_m, velocity_m_s} | glideslope {start_position_m, final_position_m,
# time_constant_s} | clohessy_wiltshire {position_m, velocity_m_s, mean_motion_rad_s} (odom = Hill frame).
# attitude: {rpy_rad, angular_velocity_rad_s (body frame)}; platform: odom_from_base_link profile
# angle = offset + rate t + amplitude sin(2 pi f t + phase) per roll/pitch/yaw.
# duration_s: scenario time wraps to 0 after it. sun_direction_odom: towards the sun (normalised).
#
# fast_tumble: the box satellite holds station at 30 m and tumbles at 6 deg/s (0.1047 rad/s) about an
# oblique body axis - the paper's Table 1 attitude-rate limit - so each frame is distorted by the
# rotation during the scan.
description: Box satellite at 30 m tumbling at 6 deg/s about an oblique axis.
models_dir: ../models
duration_s: 120
sun_direction_odom: [0.2, 0.6, 0.77]
platform:
  amplitude_rpy_rad: [0.002, 0.002, 0.002]
  frequency_hz: [0.1, 0.13, 0.07]
objects:
  - name: target
    model: box_satellite
    translation:
      linear:
        position_m: [30.6, 0.0, 0.45]
    attitude:
      rpy_rad: [0.2, -0.3, 2.9]
      angular_velocity_rad_s: [0.0314, 0.0524, 0.0838]   # |w| = 0.1047 rad/s = 6 deg/s
