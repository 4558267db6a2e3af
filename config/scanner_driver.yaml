# scanner_driver parameters (ROS 2 params-file shape). Every value here is the built-in default
# (nodes/scanner_driver/src/params.rs; a test checks they agree), so the node runs the same without it:
#   scanner_driver --ros-args --params-file config/scanner_driver.yaml
# Units are SI and radians; names carry units.
scanner_driver:
  ros__parameters:
    # Scenario (objects, motion, platform profile, sun): config/scenarios/*.yaml. A relative path is
    # taken from the working directory, then from the workspace root.
    scenario_file: config/scenarios/docking_approach.yaml
    # Raster: width x height pixels (columns = azimuth, rows = elevation), 1..4096 each.
    width: 256
    height: 256
    # Full fields of view [rad], (0, pi]; pi = bearing +-90 deg (a hemisphere). 0.349 rad = 20 deg
    # (the paper's Table 1 bearing +-10 deg).
    fov_azimuth_rad: 0.3490658503988659
    fov_elevation_rad: 0.3490658503988659
    # Frame rate [Hz], [0.001, 1000]. Every image of a frame carries the mid-scan stamp.
    frame_rate_hz: 10.0
    # Fraction of the frame period the slow (elevation) mirror spends scanning, (0, 1]; the rest is
    # its retrace. Scan duration = scan_duty / frame_rate_hz.
    scan_duty: 0.9
    # Fraction of a row period spent on pixels, (0, 1]; the rest is the fast mirror's flyback.
    # Pixel dwell = scan_duration * line_duty / (height * width).
    line_duty: 0.9
    # Noise generator seed (ChaCha8; frame k uses stream k): equal seeds give equal frames.
    seed: 1
    # Largest sagitta of the polygons that approximate cylinders and spheres [m], (0, 0.1].
    chord_error_m: 0.0005
    # Nearest range the receiver sees (transmit/receive overlap) [m]: closer hits are reported
    # without range. >= 0.
    min_range_m: 0.3
    # Farthest range simulated [m], > min_range_m (the paper's Table 1 goes to 5 mi = 8 km).
    max_range_m: 10000.0
    # Reflectance gating [dB]: returns with S/N below it have range NaN (their reflectance stays).
    # 20 dB = sigma_phi 0.1 rad keeps the two-tone unwrapping of every default mode reliable.
    snr_threshold_db: 20.0
    # Target pose / platform attitude per pixel time: per_row_linear (exact at both ends of every
    # row, linear in between; error < (w dt)^2/8, nanometres) or per_pixel (exact, slower).
    pose_sampling: per_row_linear
    # Platform attitude (odom -> base_link): profile (the scenario's roll/pitch/yaw profile) or imu
    # (sensor_msgs/Imu orientation and angular velocity received on imu_topic; identity until the
    # first message, counted in /diagnostics).
    attitude_source: profile
    imu_topic: platform/imu
    # With attitude_source imu: how long beyond the newest Imu sample (or before the oldest) the
    # attitude is extrapolated with the sample's angular velocity [s], (0, 3600]; frames farther
    # out hold the attitude reached at the limit and are counted as imu.stale (WARN) in /diagnostics.
    imu_timeout_s: 0.5
    # With attitude_source imu: an Imu sample older than the newest held by more than this [s] is a
    # clock jump (restarted IMU, looping bag, a sample stamped in the future before it): the
    # attitude track restarts from it (imu.track_reset, WARN). A sample less out of order is
    # refused (rejected.imu.invalid). (0, 1e6].
    imu_clock_jump_s: 2.0
    # Scanner mount in base_link (URDF fixed joint, docs/architecture.md): xyz [m], rpy [rad].
    scanner_mount_xyz_m: [0.6, 0.0, 0.45]
    scanner_mount_rpy_rad: [0.0, 0.0, 0.0]
    # Publish the organised point cloud scanner/points (x y z reflectance range_sigma t, float32),
    # built only in frames when the topic has a subscriber.
    publish_points: true
    # Publish TF: odom -> base_link and scanner_optical_frame -> target_truth per frame,
    # base_link -> scanner_link -> scanner_optical_frame latched on /tf_static.
    publish_tf: true
    frames:
      odom: odom
      base_link: base_link
      scanner_link: scanner_link
      optical: scanner_optical_frame
      target_truth: target_truth
    # Link budget and detector (S/N = I_sg^2 / (I_shl^2 + I_ss^2 + I_nep^2), paper section 3):
    #   P_r = P_t rho cos(theta_i) A_r eta / (pi R^2)           received laser power
    #   P_s = E Dl rho cos(theta_sun)/pi * A_r * pi (ifov/2)^2 * eta   sunlit background
    #   I_sg = M R P_r;  I_shl^2 = 2 q M^2 F R P_r B;  I_ss^2 = 2 q M^2 F R P_s B;  I_nep^2 = (M R NEP)^2 B
    #   sigma_phi = 1/sqrt(S/N) [rad];  sigma_R = Ra_fine / (2 pi) * sigma_phi [m]
    radiometry:
      laser_power_w: 1.0              # mean modulated laser power at 820 nm [W]
      aperture_diameter_m: 0.15       # receiver aperture [m]
      optics_efficiency: 0.5          # receive optics + filter transmission, (0, 1]
      responsivity_a_w: 0.5           # detector responsivity at unity gain [A/W]
      apd_gain: 50.0                  # avalanche gain M (cancels in S/N)
      excess_noise_factor: 4.0        # APD excess noise factor F, >= 1
      nep_w_sqrt_hz: 5.0e-14          # noise-equivalent power at the optical input [W/sqrt(Hz)]
      noise_bandwidth_hz: 0.0         # B [Hz]; 0 = half the pixel rate (1 / (2 dwell)), 405 kHz here
      solar_irradiance_w_m2_nm: 1.0   # sun at 820 nm [W/m^2/nm] (AM0 ~ 1.0); 0 = eclipse
      filter_bandwidth_nm: 10.0       # optical band-pass [nm]
      receiver_ifov_rad: 0.002        # receiver instantaneous field of view, full angle [rad]
    # Programmable modulation table (parallel arrays, one entry per mode). Ra = c/2f per tone; two
    # tones unwrap to Ra(B) = Ra(1) Ra(2) / |Ra(1) - Ra(2)|; coarse 0 = single tone (folds at Ra).
    #   acquisition 1.0/0.9 MHz: Ra 149.9 m, Ra(B) 1499 m, band 120..1500 m
    #   approach    10/9 MHz:    Ra 14.99 m, Ra(B) 149.9 m, band 10..140 m
    #   docking     30/27 MHz:   Ra 4.997 m, Ra(B) 49.97 m, band 0..12 m
    # mode: auto (start in the widest mode, then pick by the previous frame's median range, keeping
    # the current mode while the median stays in its band) or a mode name.
    modulation:
      mode: auto
      names: [acquisition, approach, docking]
      fine_frequency_hz: [1000000.0, 10000000.0, 30000000.0]
      coarse_frequency_hz: [900000.0, 9000000.0, 27000000.0]
      band_min_m: [120.0, 10.0, 0.0]
      band_max_m: [1500.0, 140.0, 12.0]
