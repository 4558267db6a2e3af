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
# hemisphere_sweep: obstacle-avoidance view over a whole hemisphere (the paper asks for bearing close
# to +-90 deg). Run the node with a hemispherical raster, e.g.
#   scanner_driver --ros-args -p scenario_file:=config/scenarios/hemisphere_sweep.yaml #     -p fov_azimuth_rad:=3.14159 -p fov_elevation_rad:=3.14159 -p width:=512 -p height:=256
# Objects all around the front hemisphere: the box satellite off to the left, the strut to the right,
# the CubeSat overhead, the hex satellite below.
description: Four objects spread over the front hemisphere of the scanner (run with a +-90 deg raster).
models_dir: ../models
duration_s: 300
sun_direction_odom: [0.3, -0.8, 0.5]
objects:
  - name: box_satellite_left
    model: box_satellite
    translation:
      linear:
        position_m: [8.0, 7.0, 0.45]
    attitude:
      rpy_rad: [0.0, 0.0, 2.4]
      angular_velocity_rad_s: [0.0, 0.0, 0.01]
  - name: strut_right
    model: truss_strut
    translation:
      linear:
        position_m: [3.0, -5.0, 1.5]
        velocity_m_s: [0.0, 0.01, 0.0]
    attitude:
      rpy_rad: [0.4, 1.2, 0.0]
      angular_velocity_rad_s: [0.01, 0.02, 0.0]
  - name: cubesat_overhead
    model: cubesat_3u
    translation:
      linear:
        position_m: [1.6, 0.3, 3.5]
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
