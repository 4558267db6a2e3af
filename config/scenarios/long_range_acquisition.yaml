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
# long_range_acquisition: the box satellite closes from 1 km to 100 m at 3 m/s (9.8 ft/s, inside the
# paper's +-20 ft/s). With modulation.mode auto the scanner starts in the coarse two-frequency
# acquisition mode (1.0/0.9 MHz, unambiguous to 1.5 km) and switches to the approach mode
# (10/9 MHz) once the median range leaves the acquisition band (< 120 m; the approach band's upper end is
# 140 m, the overlap is the hysteresis). Beyond ~120 m the target is too small to match a model: the
# coarse centroid (position only, docs/architecture.md) measures range and bearing.
description: Box satellite closing from 1000 m to 100 m at 3 m/s (coarse-to-fine modulation).
models_dir: ../models
duration_s: 300
sun_direction_odom: [0.3, -0.8, 0.5]
platform:
  amplitude_rpy_rad: [0.0005, 0.0005, 0.0005]
  frequency_hz: [0.05, 0.07, 0.03]
objects:
  - name: target
    model: box_satellite
    translation:
      linear:
        position_m: [1000.6, 0.0, 0.45]
        velocity_m_s: [-3.0, 0.0, 0.0]
    attitude:
      rpy_rad: [0.0, 0.0, 2.6]
      angular_velocity_rad_s: [0.0, 0.0, 0.005]
