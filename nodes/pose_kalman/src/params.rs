//! Parameters of the filter and of the `pose_kalman` node (one typed struct, as `ros2 param` shows it).
//!
//! Loaded from `config/pose_kalman.yaml` (`pose_kalman: ros__parameters:`); every field has a default and
//! [`Params::validate`] checks every range once, before the filter is built.

use serde::{Deserialize, Serialize};

use crate::Error;

/// Which process model propagates the relative translational state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ProcessModel {
    /// Open space: constant relative velocity (the reference frame is taken as inertial).
    #[default]
    ConstantVelocity,
    /// Orbital: Clohessy–Wiltshire (Hill) relative motion about a chaser on a circular orbit with mean motion
    /// [`Params::mean_motion_radps`]; the reference frame is a fixed rotation of the chaser's LVLH frame.
    ClohessyWiltshire,
}

impl<'de> Deserialize<'de> for ProcessModel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A hand-written error that names the parameter (serde's would only name the variant).
        let s = String::deserialize(d)?;
        match s.as_str() {
            "constant_velocity" => Ok(ProcessModel::ConstantVelocity),
            "clohessy_wiltshire" => Ok(ProcessModel::ClohessyWiltshire),
            other => Err(serde::de::Error::custom(format!(
                "process_model = '{other}': must be constant_velocity or clohessy_wiltshire"
            ))),
        }
    }
}

/// All parameters of pose_kalman. Units are in the names; defaults in each comment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Reference frame of the state and of every output (`header.frame_id`). Default `scanner_optical_frame`.
    /// Incoming measurements in another frame are rejected (counted).
    pub reference_frame: String,
    /// Target body frame (`child_frame_id` of odometry and TF). Default `target`.
    pub target_frame: String,
    /// Rate at which the node publishes the predicted state \[Hz\]. Default 50. Range [0.001, 1000].
    pub publish_rate_hz: f64,
    /// Also subscribe to `matching/match` (fts_msgs/ModelMatch) to receive the model's symmetry-equivalent
    /// poses. Default true.
    pub use_equivalent_poses: bool,
    /// With `use_equivalent_poses`: how long a `matching/pose` message waits for the `matching/match` of
    /// the same stamp (which carries the equivalent poses) before it is used alone \[s\]. Default 0.1.
    /// Range [0, 1].
    pub match_wait_s: f64,
    /// Publish TF `reference_frame -> target_frame`. Default true.
    pub publish_tf: bool,

    /// Process model: `constant_velocity` (default) or `clohessy_wiltshire`.
    pub process_model: ProcessModel,
    /// Mean motion n of the chaser's circular orbit [rad/s] (Clohessy–Wiltshire only). Default 0.0011313
    /// (400 km altitude, period 92.6 min). Range [0, 0.01].
    pub mean_motion_radps: f64,
    /// Rotation LVLH-from-reference as roll, pitch, yaw \[rad\] (R = Rz(yaw) Ry(pitch) Rx(roll)); LVLH is the
    /// Hill frame x radial (away from Earth), y along-track, z orbit normal. Clohessy–Wiltshire only; the
    /// chaser is assumed to hold this attitude in its LVLH frame. Default [0, 0, 0] (identity). Each in [-pi, pi].
    pub lvlh_from_reference_rpy_rad: [f64; 3],
    /// Rotation from the reference frame to the body axes in which roll/pitch/yaw are reported (x forward,
    /// y left, z up: `scanner_link` for `scanner_optical_frame`), as roll, pitch, yaw \[rad\], URDF convention.
    /// Default [-pi/2, 0, -pi/2] (REP-103 optical frame). Each in [-pi, pi].
    pub body_from_reference_rpy_rad: [f64; 3],

    /// Amplitude spectral density of the unmodelled relative acceleration along the line of sight, white,
    /// in the filter frame [m/s^2/sqrt(Hz)] (across it: `lateral_accel_noise_mps2_per_sqrt_hz`) (process noise PSD is its square). Default 0.02: covers the
    /// chaser's glideslope braking up to the docking demo's 0.107 m/s² (3.2 m/s at 100 m, 30 s time
    /// constant: fts_eval range-rate RMS 10 mm/s against 12 mm/s required; at 0.002 the constant-velocity
    /// model lags by 20–90 mm/s there, the gate rejects the measurements and the track restarts) while the
    /// lateral velocity noise stays ~3 mm/s with ~1 mm single-frame position noise; in the
    /// platform-stabilised frame the platform's roll/pitch/yaw need none of it. Range (0, 10].
    pub linear_accel_noise_mps2_per_sqrt_hz: f64,
    /// Amplitude spectral density of the unmodelled relative acceleration *across* the line of sight (the
    /// direction of the target from the filter-frame origin) [m/s^2/sqrt(Hz)]; `linear_accel_noise_...`
    /// applies along it. A closing manoeuvre (glideslope braking) accelerates along the line of sight; across
    /// it a free target or a straight approach has no unmodelled acceleration, and this noise sets the
    /// lateral velocity noise, hence the bearing rate: Table 1's 0.003 deg/s at 5 m is 0.26 mm/s.
    /// Default 1e-3 (docking_demo in fts_eval, 120 s: bearing-rate RMS az/el 0.0091/0.0031 deg/s at the
    /// isotropic 0.02, 0.0020/0.0009 at 2e-3, 0.0012/0.0014 at 5e-4; below ~5e-4 the velocity follows
    /// the matcher's slowly varying position biases at 30 m). Range (0, 10].
    pub lateral_accel_noise_mps2_per_sqrt_hz: f64,
    /// Amplitude spectral density of the unmodelled angular acceleration of the target, white, isotropic
    /// [rad/s^2/sqrt(Hz)]. Default 1e-4: a torque-free target's rate is constant but for the precession of
    /// an unequal-inertia body, and Table 1's attitude-rate accuracy (0.01 °/s = 1.75e-4 rad/s) with the
    /// matcher's ~0.04° single-frame attitude noise at 10 Hz needs an ASD ≤ 1.3e-4 (steady-state rate σ
    /// ≈ 1.19 q^(3/4) (σ_θ² T)^(1/8)); raise it for targets with large angular accelerations (a fast
    /// tumbler of very unequal inertias: up to ~ω²). Range (0, 10].
    pub angular_accel_noise_radps2_per_sqrt_hz: f64,
    /// Angular acceleration ASD while a track has not converged yet [rad/s^2/sqrt(Hz)] (the linear noise is
    /// then isotropic at `linear_accel_noise_mps2_per_sqrt_hz`). Default 1e-3: the matcher's first frames of
    /// a track can be biased by 0.1–0.3 deg while claiming 0.03 deg (fast_tumble's first second); with the
    /// nominal 1e-4 the rate learnt from them lingered for ~4 s after convergence (attitude-rate error
    /// 0.087 deg/s at convergence against a reported 1σ of 0.044), with 1e-3 the reported 1σ covers it
    /// (0.078) and it is gone ~2 s sooner. Range (0, 10].
    pub initial_angular_accel_noise_radps2_per_sqrt_hz: f64,
    /// 1-sigma of a measurement's effective time within its frame [s]: the surfaces a pose is fitted to
    /// are scanned at different instants of the frame's raster, so the pose belongs to an instant near,
    /// not at, the mid-scan stamp. The filter adds the attitude this uncertainty implies,
    /// `measurement_time_sigma_s² · a aᵀ` with `a` the predicted rate of the target's attitude in the
    /// filter frame [rad/s], to each measurement's rotation covariance (a tumbling target's frames are
    /// then weighted by their true attitude error along the spin axis). Default 0.026 (the 10 Hz
    /// scanner's 0.09 s scan, uniform: 0.09/√12; fast_tumble's 6 deg/s then adds 0.16 deg 1σ along the
    /// spin axis, where its frames are off by up to 0.33 deg). 0 disables. Range [0, 1].
    pub measurement_time_sigma_s: f64,
    /// 1-sigma of the initial relative velocity, per axis [m/s]. Default 3 (Table 1 range rate up to
    /// ±20 ft/s = 6.1 m/s at 2σ). Range (0, 100].
    pub initial_velocity_sigma_mps: f64,
    /// 1-sigma of the initial angular rate, per axis [rad/s]. Default 0.1 (~6 deg/s, Table 1's attitude-rate
    /// range). Range (0, 10].
    pub initial_angular_rate_sigma_radps: f64,

    /// Mahalanobis gate: a measurement whose squared Mahalanobis distance to the prediction exceeds this
    /// (chi-square, 6 degrees of freedom) is rejected and counted. Default 22.458 (p = 0.999). Range (0, 1e9].
    pub mahalanobis_gate_chi2: f64,
    /// Factor on every measurement covariance (variance scale, robot_localization-style): for a sensor
    /// known to be over- (> 1) or under-confident (< 1). Default 1. Range [1e-3, 1e6].
    pub measurement_covariance_scale: f64,
    /// Adaptive measurement noise: the median squared Mahalanobis distance of every
    /// `adaptive_noise_window` measurements (accepted and gated alike) is compared with the χ²₆ median
    /// (5.35); when it is off by more than a factor 1.5 the covariance scale is multiplied by the ratio,
    /// kept in [1, `max_adaptive_noise_scale`]. Makes the filter robust to a consistently overconfident
    /// sensor (which a fixed gate would otherwise mostly reject) while sporadic outliers stay gated.
    /// Default true.
    pub adaptive_measurement_noise: bool,
    /// Measurements per adaptation step. Default 20 (2 s at 10 Hz). Range [5, 1000].
    pub adaptive_noise_window: u32,
    /// Largest adaptive variance scale (100 = σ × 10). Default 100. Range [1, 1e6].
    pub max_adaptive_noise_scale: f64,
    /// Non-rotating frame of the chaser (REP-105 `odom`) in which the filter runs when the node has TF
    /// `platform_frame → reference_frame` (scanner_driver publishes `odom → base_link` per frame and the
    /// static mount): the platform's roll, pitch and yaw are then not mistaken for target motion. Empty:
    /// never stabilise (the reference frame is taken as inertial). Default `odom`.
    pub platform_frame: String,
    /// How far past the newest platform TF sample the attitude may be extrapolated (quadratic, from the
    /// last three samples) for a measurement or an output \[s\]; later ones are counted as missing
    /// attitude. Default 0.3 (three frames at 10 Hz). Range [0, 5].
    pub attitude_max_extrapolation_s: f64,
    /// Floor for zero/negative position variances in a measurement [m^2]; each floored value is counted.
    /// Default 1e-8 (0.1 mm). Range (0, 1].
    pub min_position_variance_m2: f64,
    /// Floor for zero/negative rotation variances in a measurement [rad^2]; counted. Default 1e-10
    /// (1e-5 rad). Range (0, 1].
    pub min_rotation_variance_rad2: f64,
    /// A measurement whose position 1σ exceeds this in every direction (the square root of the smallest
    /// eigenvalue of its position covariance) carries no usable position information and is rejected and
    /// counted (`rejected.uninformative_covariance`) instead of being fused and keeping the track alive
    /// \[m\]. Likewise, whatever this value, a full pose measurement (rotation variances not all at the
    /// "unmeasured" 1e3 rad² of a centroid measurement) whose attitude 1σ exceeds π rad in every direction.
    /// Default 1000: ten times the 100 m from which the paper's docking approach starts, and hundreds of
    /// times the worst 1σ the matcher reports (its coarse centroid at 100 m: about 1 m; a direction its fit
    /// leaves unobservable: 100 m, and never all three). Range (0, 1e6].
    pub max_measurement_std_m: f64,
    /// Out-of-order policy: measurements up to this much older than the newest one are inserted in stamp
    /// order and the filter is re-run from the stored state before them \[s\]; older ones are rejected and
    /// counted. 0 disables re-filtering (every late measurement is rejected). Default 1.0. Range [0, 60].
    pub history_s: f64,
    /// Status becomes `coasting` when no measurement was accepted for longer than this \[s\]. Default 0.5.
    /// Range (0, reinit_timeout_s].
    pub coasting_after_s: f64,
    /// After this long without an accepted measurement the estimate is `lost` (not published) and the next
    /// valid measurement re-initialises the filter \[s\]. Default 5.0. Range (0, 3600].
    pub reinit_timeout_s: f64,
    /// Outlier stamps: a measurement whose stamp would end a track that is not lost — later than the newest
    /// accepted measurement by more than `reinit_timeout_s`, or older than the newest by more than
    /// `max(history_s, reinit_timeout_s)`, while at the time it is processed the track has had an accepted
    /// measurement within `reinit_timeout_s` (a zero, future or stale stamp) — is rejected and counted, unless
    /// this many consecutive such measurements agree on a new time line (stamps increasing, each within
    /// `reinit_timeout_s` of the previous: a clock reset or a restarted source), when the track is
    /// re-initialised on them once. 1: the first measurement on a new time line re-initialises (no outlier
    /// protection). A lost track is re-initialised by the next measurement whatever its stamp. Default 3.
    /// Range [1, 100].
    pub stamp_jump_confirmations: u32,
    /// Status stays `initialising` until this many measurements were accepted since (re)initialisation
    /// (velocity and rate need at least two). Default 3. Range [1, 1000].
    pub tracking_after_measurements: u32,
    /// Convergence, velocity: the track stays `initialising` until, after at least
    /// `tracking_after_measurements` accepted measurements, the filter's own 1σ of the relative velocity is
    /// at most this on every axis [m/s] — the velocity is then determined by the measurements, not by the
    /// prior. Default 0.06 (2 % of the default initial sigma 3 m/s; 1 % of Table 1's ±20 ft/s span). Range
    /// (0, 100].
    pub converged_velocity_sigma_mps: f64,
    /// Convergence, angular rate: as `converged_velocity_sigma_mps` for the 1σ of the body rate on every
    /// axis [rad/s], once the attitude is measured (a track of attitude-less centroid measurements converges
    /// on velocity alone). Default 5e-3 (0.29 deg/s: 5 % of the default initial sigma 0.1 rad/s and of
    /// Table 1's ±6 deg/s span). Range (0, 10].
    pub converged_angular_rate_sigma_radps: f64,
    /// Convergence, consistency: the last this many accepted full-pose measurements (position-only ones
    /// are not counted and do not break the run) each had a squared Mahalanobis innovation distance within
    /// `converged_innovation_chi2`; a lone measurement rejected by the gate (an outlier frame) does not
    /// break it either, two rejected in a row do. A covariance that has shrunk on measurements the state does not in fact
    /// agree with (biased start-up frames absorbed into a wrong rate) shows as inconsistent innovations, and
    /// the estimate is not reported converged until they are consistent again. Until then the start-up
    /// angular noise (`initial_angular_accel_noise_radps2_per_sqrt_hz`) applies, so the run is also the
    /// time the rate has to forget the start-up frames and learn from consistent ones. 0 disables.
    /// Default 30 (3 s at 10 Hz): the body rate of a line through N frames of 1σ `σa` over T seconds
    /// has 1σ `√12 σa / (√N T)`, 0.01 deg/s per axis after T = 2.7 s for σa = 0.04 deg at 10 Hz
    /// (fast_tumble 30 s, attitude rate RMS over every converged sample: 10 → 0.0278 deg/s,
    /// 20 → 0.0084, 30 → 0.0054). Range [0, 1000].
    pub converged_consistent_measurements: u32,
    /// Innovation bound of `converged_consistent_measurements`, squared Mahalanobis distance, chi-square
    /// 6 dof; 16.812 is p = 0.99. Range (0, 1e9].
    pub converged_innovation_chi2: f64,
    /// Re-acquisition: after this many consecutive gated measurements, a fresh track is started from them
    /// (initialised on the first, updated by the others) and replaces the current one if it accepts every
    /// one of them — the measurements agree among themselves and the track does not. Avoids coasting until
    /// `reinit_timeout_s` on a velocity or rate learnt from biased start-up measurements. 0 disables. Default
    /// 5 (0.5 s at 10 Hz). Range [0, 1000] (1 is not allowed: one measurement is no evidence).
    pub reacquire_after_gated: u32,
    /// Mahalanobis gate of a position-only (centroid) measurement, squared distance, chi-square 3 dof;
    /// 16.266 is p = 0.999 (the same probability as the default 6-dof gate). Range (0, 1e9].
    pub position_only_gate_chi2: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            reference_frame: "scanner_optical_frame".into(),
            target_frame: "target".into(),
            publish_rate_hz: 50.0,
            use_equivalent_poses: true,
            match_wait_s: 0.1,
            publish_tf: true,
            process_model: ProcessModel::ConstantVelocity,
            mean_motion_radps: 0.001_131_3,
            lvlh_from_reference_rpy_rad: [0.0, 0.0, 0.0],
            body_from_reference_rpy_rad: [
                -std::f64::consts::FRAC_PI_2,
                0.0,
                -std::f64::consts::FRAC_PI_2,
            ],
            linear_accel_noise_mps2_per_sqrt_hz: 0.02,
            lateral_accel_noise_mps2_per_sqrt_hz: 1.0e-3,
            initial_angular_accel_noise_radps2_per_sqrt_hz: 1.0e-3,
            angular_accel_noise_radps2_per_sqrt_hz: 1e-4,
            measurement_time_sigma_s: 0.026,
            initial_velocity_sigma_mps: 3.0,
            initial_angular_rate_sigma_radps: 0.1,
            mahalanobis_gate_chi2: 22.458,
            measurement_covariance_scale: 1.0,
            adaptive_measurement_noise: true,
            adaptive_noise_window: 20,
            max_adaptive_noise_scale: 100.0,
            platform_frame: "odom".into(),
            attitude_max_extrapolation_s: 0.3,
            min_position_variance_m2: 1e-8,
            min_rotation_variance_rad2: 1e-10,
            max_measurement_std_m: 1000.0,
            history_s: 1.0,
            coasting_after_s: 0.5,
            reinit_timeout_s: 5.0,
            stamp_jump_confirmations: 3,
            tracking_after_measurements: 3,
            converged_velocity_sigma_mps: 0.06,
            converged_angular_rate_sigma_radps: 5e-3,
            converged_consistent_measurements: 30,
            converged_innovation_chi2: 16.812,
            reacquire_after_gated: 5,
            position_only_gate_chi2: 16.266,
        }
    }
}

fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), Error> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value: value.to_string(),
            allowed,
        })
    }
}

impl Params {
    /// Checks every parameter against its documented range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending parameter, its value and the allowed range.
    pub fn validate(&self) -> Result<(), Error> {
        let pi = std::f64::consts::PI;
        for (name, s) in [
            ("reference_frame", &self.reference_frame),
            ("target_frame", &self.target_frame),
        ] {
            if s.trim().is_empty() {
                return Err(Error::InvalidParameter {
                    name,
                    value: format!("{s:?}"),
                    allowed: "a non-empty frame id",
                });
            }
        }
        if self.reference_frame == self.target_frame {
            return Err(Error::InvalidParameter {
                name: "target_frame",
                value: format!("{:?}", self.target_frame),
                allowed: "a frame id different from reference_frame",
            });
        }
        let p = self.publish_rate_hz;
        check(
            "publish_rate_hz",
            p,
            (0.001..=1000.0).contains(&p),
            "[0.001, 1000]",
        )?;
        let w = self.match_wait_s;
        check("match_wait_s", w, (0.0..=1.0).contains(&w), "[0, 1]")?;
        let n = self.mean_motion_radps;
        check(
            "mean_motion_radps",
            n,
            (0.0..=0.01).contains(&n),
            "[0, 0.01]",
        )?;
        for a in self.lvlh_from_reference_rpy_rad {
            check(
                "lvlh_from_reference_rpy_rad",
                a,
                a.abs() <= pi + 1e-9,
                "each in [-pi, pi]",
            )?;
        }
        for a in self.body_from_reference_rpy_rad {
            check(
                "body_from_reference_rpy_rad",
                a,
                a.abs() <= pi + 1e-9,
                "each in [-pi, pi]",
            )?;
        }
        let v = self.linear_accel_noise_mps2_per_sqrt_hz;
        check(
            "linear_accel_noise_mps2_per_sqrt_hz",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let v = self.lateral_accel_noise_mps2_per_sqrt_hz;
        check(
            "lateral_accel_noise_mps2_per_sqrt_hz",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let v = self.initial_angular_accel_noise_radps2_per_sqrt_hz;
        check(
            "initial_angular_accel_noise_radps2_per_sqrt_hz",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let v = self.angular_accel_noise_radps2_per_sqrt_hz;
        check(
            "angular_accel_noise_radps2_per_sqrt_hz",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let v = self.measurement_time_sigma_s;
        check(
            "measurement_time_sigma_s",
            v,
            (0.0..=1.0).contains(&v),
            "[0, 1]",
        )?;
        let v = self.initial_velocity_sigma_mps;
        check(
            "initial_velocity_sigma_mps",
            v,
            v > 0.0 && v <= 100.0,
            "(0, 100]",
        )?;
        let v = self.initial_angular_rate_sigma_radps;
        check(
            "initial_angular_rate_sigma_radps",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let v = self.mahalanobis_gate_chi2;
        check("mahalanobis_gate_chi2", v, v > 0.0 && v <= 1e9, "(0, 1e9]")?;
        let v = self.measurement_covariance_scale;
        check(
            "measurement_covariance_scale",
            v,
            (1e-3..=1e6).contains(&v),
            "[1e-3, 1e6]",
        )?;
        let k = self.adaptive_noise_window;
        if !(5..=1000).contains(&k) {
            return Err(Error::InvalidParameter {
                name: "adaptive_noise_window",
                value: k.to_string(),
                allowed: "[5, 1000]",
            });
        }
        let v = self.max_adaptive_noise_scale;
        check(
            "max_adaptive_noise_scale",
            v,
            (1.0..=1e6).contains(&v),
            "[1, 1e6]",
        )?;
        let v = self.attitude_max_extrapolation_s;
        check(
            "attitude_max_extrapolation_s",
            v,
            (0.0..=5.0).contains(&v),
            "[0, 5]",
        )?;
        if self.platform_frame == self.reference_frame || self.platform_frame == self.target_frame {
            return Err(Error::InvalidParameter {
                name: "platform_frame",
                value: format!("{:?}", self.platform_frame),
                allowed: "empty or a frame id other than reference_frame and target_frame",
            });
        }
        let v = self.min_position_variance_m2;
        check("min_position_variance_m2", v, v > 0.0 && v <= 1.0, "(0, 1]")?;
        let v = self.min_rotation_variance_rad2;
        check(
            "min_rotation_variance_rad2",
            v,
            v > 0.0 && v <= 1.0,
            "(0, 1]",
        )?;
        let v = self.max_measurement_std_m;
        check("max_measurement_std_m", v, v > 0.0 && v <= 1e6, "(0, 1e6]")?;
        let v = self.history_s;
        check("history_s", v, (0.0..=60.0).contains(&v), "[0, 60]")?;
        let v = self.reinit_timeout_s;
        check("reinit_timeout_s", v, v > 0.0 && v <= 3600.0, "(0, 3600]")?;
        let v = self.coasting_after_s;
        check(
            "coasting_after_s",
            v,
            v > 0.0 && v <= self.reinit_timeout_s,
            "(0, reinit_timeout_s]",
        )?;
        let k = self.tracking_after_measurements;
        if !(1..=1000).contains(&k) {
            return Err(Error::InvalidParameter {
                name: "tracking_after_measurements",
                value: k.to_string(),
                allowed: "[1, 1000]",
            });
        }
        let v = self.converged_velocity_sigma_mps;
        check(
            "converged_velocity_sigma_mps",
            v,
            v > 0.0 && v <= 100.0,
            "(0, 100]",
        )?;
        let v = self.converged_angular_rate_sigma_radps;
        check(
            "converged_angular_rate_sigma_radps",
            v,
            v > 0.0 && v <= 10.0,
            "(0, 10]",
        )?;
        let k = self.converged_consistent_measurements;
        if k > 1000 {
            return Err(Error::InvalidParameter {
                name: "converged_consistent_measurements",
                value: k.to_string(),
                allowed: "[0, 1000]",
            });
        }
        let v = self.converged_innovation_chi2;
        check(
            "converged_innovation_chi2",
            v,
            v > 0.0 && v <= 1e9,
            "(0, 1e9]",
        )?;
        let k = self.stamp_jump_confirmations;
        if !(1..=100).contains(&k) {
            return Err(Error::InvalidParameter {
                name: "stamp_jump_confirmations",
                value: k.to_string(),
                allowed: "[1, 100]",
            });
        }
        let k = self.reacquire_after_gated;
        if k == 1 || k > 1000 {
            return Err(Error::InvalidParameter {
                name: "reacquire_after_gated",
                value: k.to_string(),
                allowed: "0 (off) or [2, 1000]",
            });
        }
        let v = self.position_only_gate_chi2;
        check(
            "position_only_gate_chi2",
            v,
            v > 0.0 && v <= 1e9,
            "(0, 1e9]",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Params::default().validate().unwrap();
    }

    #[test]
    fn out_of_range_names_parameter_value_and_range() {
        let p = Params {
            mahalanobis_gate_chi2: -1.0,
            ..Params::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(
            e.contains("mahalanobis_gate_chi2") && e.contains("-1") && e.contains("(0, 1e9]"),
            "{e}"
        );
        let p = Params {
            coasting_after_s: 10.0,
            ..Params::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("coasting_after_s")
        );
        let p = Params {
            linear_accel_noise_mps2_per_sqrt_hz: f64::NAN,
            ..Params::default()
        };
        assert!(p.validate().is_err());
    }

    #[test]
    fn yaml_file_matches_defaults_and_unknown_keys_are_refused() {
        let text = include_str!("../../../config/pose_kalman.yaml");
        let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(text).unwrap();
        let inner = doc["pose_kalman"]["ros__parameters"].clone();
        let p: Params = serde_yaml_ng::from_value(inner).unwrap();
        assert_eq!(p, Params::default());
        let bad: Result<Params, _> = serde_yaml_ng::from_str("publish_rate: 5.0");
        assert!(bad.is_err());
        let m: Params = serde_yaml_ng::from_str("process_model: clohessy_wiltshire").unwrap();
        assert_eq!(m.process_model, ProcessModel::ClohessyWiltshire);
        let e = serde_yaml_ng::from_str::<Params>("process_model: kepler")
            .unwrap_err()
            .to_string();
        assert!(e.contains("process_model = 'kepler'"), "{e}");
    }
}
