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
# docking_demo (the demo's scenario): docking_approach in a shorter time, for a two-minute demo: the box
# satellite, docking port (+x face) towards the chaser, tumbling slowly (0.9 deg/s), approaches on a
# glideslope from 100 m to 2.0 m between the scanner and the docking port with a 30 s time constant
# (closing at 3.2 m/s = 10.5 ft/s initially, within 30 m after ~40 s, ~5 m after 120 s); the platform rolls, pitches and yaws
# by a few mrad; a 3U CubeSat drifts past the robot's arm 1.5 m ahead of the scanner.
description: The docking approach in two minutes (glideslope time constant 30 s); a CubeSat drifts past the arm.
models_dir: ../models
duration_s: 200
sun_direction_odom: [0.3, -0.8, 0.5]
platform:
  amplitude_rpy_rad: [0.003, 0.004, 0.003]
  frequency_hz: [0.05, 0.07, 0.03]
  phase_rad: [0.0, 1.0, 2.0]
objects:
  - name: target
    model: box_satellite
    translation:
      glideslope:
        start_position_m: [100.0, 0.0, 0.45]
        final_position_m: [3.55, 0.0, 0.45]   # docking port tip 2.0 m ahead of the scanner
        time_constant_s: 30.0
    attitude:
      rpy_rad: [0.0, 0.0, 3.141592653589793]  # docking port faces the chaser
      angular_velocity_rad_s: [0.004, 0.008, 0.012]
  - name: drifting_cubesat
    model: cubesat_3u
    translation:
      linear:
        position_m: [2.1, 3.0, 0.6]
        velocity_m_s: [0.0, -0.05, 0.0]
    attitude:
      rpy_rad: [0.3, 0.2, 0.1]
      angular_velocity_rad_s: [0.05, -0.03, 0.08]
