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
# cooperative_targets: the JSC-style cooperative case of the paper for comparison: the box satellite
# at 20 m carries four corner-cube retro-reflectors (gain 1000 over a white Lambertian surface,
# 25 mm aperture radius) on its docking face, around the port. They saturate the reflectance channel.
description: Box satellite at 20 m with four retro-reflectors on the docking face.
models_dir: ../models
duration_s: 120
sun_direction_odom: [0.3, -0.8, 0.5]
platform:
  amplitude_rpy_rad: [0.002, 0.002, 0.002]
  frequency_hz: [0.05, 0.07, 0.03]
objects:
  - name: target
    model: box_satellite
    translation:
      linear:
        position_m: [20.6, 0.0, 0.45]
    attitude:
      rpy_rad: [0.0, 0.1, 3.041592653589793]
      angular_velocity_rad_s: [0.0, 0.0, 0.003]
    retro_reflectors:
      - {name: rr_py_pz, xyz: [0.76, 0.2, 0.6], radius_m: 0.025, gain: 1000}
      - {name: rr_ny_pz, xyz: [0.76, -0.45, 0.55], radius_m: 0.025, gain: 1000}
      - {name: rr_ny_nz, xyz: [0.76, -0.45, -0.55], radius_m: 0.025, gain: 1000}
      - {name: rr_py_nz, xyz: [0.76, 0.35, -0.65], radius_m: 0.025, gain: 1000}
