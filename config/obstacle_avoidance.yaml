# obstacle_avoidance (issue 7): telerobot URDF against range-derived occupancy.
# Every parameter with its default; units in the names. Load with
#   obstacle_avoidance --ros-args --params-file config/obstacle_avoidance.yaml
obstacle_avoidance:
  ros__parameters:
    # Robot URDF (expanded). Relative paths are searched from the working directory upwards.
    urdf_path: "urdf/fts_telerobot.urdf"
    # Extra package:// locations, "name=/path/to/package" (AMENT_PREFIX_PATH is searched too).
    package_paths: [""]
    # Report / occupancy frame and range image frame (links of the URDF).
    base_frame: "base_link"
    scanner_frame: "scanner_optical_frame"

    # --- occupancy ---
    voxel_size_m: 0.05              # voxel edge [m], 0.01..0.5
    min_range_m: 0.3                # returns closer are ignored [m]
    max_integration_range_m: 6.0    # hits and free space integrated up to this range [m]
    max_range_sigma_m: 0.10         # returns noisier than this are ignored [m]
    clearing_sigma_factor: 2.0      # free space stops this many sigmas before a return
    discretize: true                # one clearing ray per end voxel and scan (OctoMap discretize)
    bracketed_start_voxels: 1.0     # a finer ray starts where its coarser image neighbours are this far apart [voxels]; 0 = off
    hit_probability: 0.7            # OctoMap defaults
    miss_probability: 0.4
    clamp_min_probability: 0.12
    clamp_max_probability: 0.97
    occupied_probability: 0.5       # occupied above this probability
    decay_time_constant_s: 30.0     # cells not re-observed relax to unknown [s]; 0 = no decay
    max_bricks: 16384               # memory bound: 8x8x8-voxel bricks of 4 KiB (64 MiB)
    self_filter_padding_m: 0.05     # returns within this of the robot's shapes are the robot [m]

    # --- checks ---
    warning_margin_m: 0.30          # to occupied space [m]
    stop_margin_m: 0.10             # stop is raised inside this [m]
    self_warning_margin_m: 0.10     # between links [m]
    self_stop_margin_m: 0.03
    query_radius_m: 1.0             # farther obstacles are reported at +inf [m]
    self_collision: true
    unknown_as_occupied: false      # treat unknown space inside the workspace box as occupied
    workspace_min_m: [-1.0, -2.5, -2.0]
    workspace_max_m: [3.5, 2.5, 2.5]
    max_trajectory_samples: 20000   # longer trajectory checks are refused, not thinned

    # --- outputs ---
    report_rate_hz: 10.0            # report, stop and markers [Hz]
    marker_max_voxels: 20000
