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
# strut_retrieval: a dropped truss strut (the paper's section 4 example) 15 m ahead, tumbling at
# 2 deg/s, drifting on a Clohessy-Wiltshire relative orbit (LEO mean motion 0.00113 rad/s) while the
# chaser closes in; the platform slews slowly in yaw.
description: Dropped 3 m truss strut tumbling at 2 deg/s on a CW relative orbit, 15 m ahead.
models_dir: ../models
duration_s: 200
sun_direction_odom: [-0.4, 0.5, 0.77]
platform:
  rate_rpy_rad_s: [0.0, 0.0, 0.0002]
  amplitude_rpy_rad: [0.002, 0.003, 0.0]
  frequency_hz: [0.08, 0.05, 0.0]
objects:
  - name: strut
    model: truss_strut
    translation:
      clohessy_wiltshire:
        position_m: [15.6, 0.0, 0.45]
        velocity_m_s: [-0.05, 0.0, 0.0]
        mean_motion_rad_s: 0.00113
    attitude:
      rpy_rad: [1.2, 0.4, 0.3]
      angular_velocity_rad_s: [0.02, 0.025, 0.01]   # 2.0 deg/s
