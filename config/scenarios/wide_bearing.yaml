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
# wide_bearing: hemisphere_sweep with the target (objects[0], the box satellite) moved to 10.6 m at
# azimuth +84.6 deg (left, near the edge of the +-90 deg raster): Table 1 at the paper's bearing
# "to +-90 deg". wide_bearing.params.yaml beside this file gives scanner_driver the same
# hemispherical raster (pi x pi rad, 512 x 256). The strut, CubeSat and hex satellite are as in
# hemisphere_sweep.
description: Hemispheric raster; the target at 84.6 deg azimuth; the hemisphere_sweep obstacles near the arms.
models_dir: ../models
duration_s: 300
sun_direction_odom: [0.3, -0.8, 0.5]
platform:
  amplitude_rpy_rad: [0.002, 0.002, 0.002]
  frequency_hz: [0.05, 0.07, 0.03]
objects:
  - name: box_satellite_left
    model: box_satellite
    translation:
      linear:
        position_m: [1.6, 10.5, 0.45]
    attitude:
      rpy_rad: [0.0, 0.0, 2.4]
      angular_velocity_rad_s: [0.0, 0.0, 0.01]
  - name: strut_right
    model: truss_strut
    translation:
      linear:
        position_m: [1.4, -3.2, 0.1]
        velocity_m_s: [0.0, 0.10, 0.0]
    attitude:
      rpy_rad: [0.0, 0.0, 0.3]
      angular_velocity_rad_s: [0.0, 0.0, 0.0]
  - name: cubesat_overhead
    model: cubesat_3u
    translation:
      linear:
        position_m: [1.3, 0.3, 1.9]
        velocity_m_s: [0.0, 0.0, -0.06]
    attitude:
      angular_velocity_rad_s: [0.05, 0.0, 0.02]
  - name: hex_satellite_below
    model: hex_satellite
    translation:
      linear:
        position_m: [7.0, -1.0, -5.0]
    attitude:
      rpy_rad: [0.3, 0.0, 0.0]
      angular_velocity_rad_s: [0.0, 0.0, 0.02]
