# Parameters for config/scenarios/wide_bearing.yaml (ROS 2 params-file shape). fts_eval and the
# launch scripts (--scenario) apply this file to every node after config/<node>.yaml:
#   launch_scripts/sensing_suite.sh --scenario config/scenarios/wide_bearing.yaml
#   target/release/fts_eval config/scenarios/hemisphere_sweep.yaml
scanner_driver:
  ros__parameters:
    # The whole front hemisphere: +-90 deg in azimuth and elevation (the paper's bearing to +-90 deg).
    fov_azimuth_rad: 3.141592653589793
    fov_elevation_rad: 3.141592653589793
    width: 512
    height: 256
model_matching:
  ros__parameters:
    # The target is known (a servicing mission knows what it docks with): match only its model, so
    # the strut and the CubeSat near the arms are obstacles, not candidate targets.
    model_ids: [box_satellite]
