//! Parameters of the scanner driver (the same struct `ros2 param` shows; every default is documented
//! in `config/scanner_driver.yaml`).

use crate::amcw::{ModulationMode, Radiometry};
use crate::error::{ScannerError, invalid};
use serde::{Deserialize, Serialize};

/// The programmable modulation table as parallel arrays (one entry per mode; ROS parameters cannot
/// hold lists of structs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ModulationParams {
    /// `auto` (select by range band from the previous frame's median range) or one of `names`.
    pub mode: String,
    /// Mode names.
    pub names: Vec<String>,
    /// Fine (higher) modulation frequency of each mode \[Hz\]; sets the precision, Ra = c/2f.
    pub fine_frequency_hz: Vec<f64>,
    /// Second (lower) frequency of each mode \[Hz\] for two-frequency unwrapping; 0 = single frequency.
    pub coarse_frequency_hz: Vec<f64>,
    /// Lower end of each mode's range band \[m\].
    pub band_min_m: Vec<f64>,
    /// Upper end of each mode's range band \[m\].
    pub band_max_m: Vec<f64>,
}

impl Default for ModulationParams {
    fn default() -> Self {
        ModulationParams {
            mode: "auto".into(),
            names: vec!["acquisition".into(), "approach".into(), "docking".into()],
            fine_frequency_hz: vec![1.0e6, 10.0e6, 30.0e6],
            coarse_frequency_hz: vec![0.9e6, 9.0e6, 27.0e6],
            band_min_m: vec![120.0, 10.0, 0.0],
            band_max_m: vec![1500.0, 140.0, 12.0],
        }
    }
}

impl ModulationParams {
    /// The table as modes (after [`ScannerParams::validate`]).
    pub fn modes(&self) -> Vec<ModulationMode> {
        (0..self.names.len())
            .map(|k| ModulationMode {
                name: self.names[k].clone(),
                frequencies_hz: if self.coarse_frequency_hz[k] > 0.0 {
                    vec![self.fine_frequency_hz[k], self.coarse_frequency_hz[k]]
                } else {
                    vec![self.fine_frequency_hz[k]]
                },
                band_min_m: self.band_min_m[k],
                band_max_m: self.band_max_m[k],
            })
            .collect()
    }
}

/// Frame names (REP-105, `docs/architecture.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FrameParams {
    /// Local frame of the chaser.
    pub odom: String,
    /// Platform body.
    pub base_link: String,
    /// Scanner mount.
    pub scanner_link: String,
    /// Frame of every image and point.
    pub optical: String,
    /// Child frame of the truth odometry.
    pub target_truth: String,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            odom: "odom".into(),
            base_link: "base_link".into(),
            scanner_link: "scanner_link".into(),
            optical: "scanner_optical_frame".into(),
            target_truth: "target_truth".into(),
        }
    }
}

/// Every parameter of the scanner driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ScannerParams {
    /// Scenario file; a relative path is taken from the working directory, then from the workspace root.
    pub scenario_file: String,
    /// Image width = columns = azimuth samples, 1..4096.
    pub width: u32,
    /// Image height = rows = elevation samples, 1..4096.
    pub height: u32,
    /// Full azimuth field of view \[rad\], (0, π] (π = bearing ±90°, a hemisphere).
    pub fov_azimuth_rad: f64,
    /// Full elevation field of view \[rad\], (0, π].
    pub fov_elevation_rad: f64,
    /// Frame rate \[Hz\], [0.001, 1000] (a frame at least every 1000 s).
    pub frame_rate_hz: f64,
    /// Fraction of the frame period spent scanning (the slow mirror's retrace takes the rest), (0, 1].
    pub scan_duty: f64,
    /// Fraction of a row period spent on pixels (the fast mirror's flyback takes the rest), (0, 1].
    pub line_duty: f64,
    /// Seed of the noise generator (frame k uses stream k of a ChaCha8 generator).
    pub seed: u64,
    /// Largest sagitta of the polygons approximating cylinders and spheres \[m\], (0, 0.1].
    pub chord_error_m: f64,
    /// Nearest range the receiver sees (transmit/receive overlap) \[m\]; closer hits are gated, ≥ 0.
    pub min_range_m: f64,
    /// Farthest range simulated \[m\] (> min_range_m).
    pub max_range_m: f64,
    /// Reflectance gating: returns whose S/N is below this are reported without range (NaN) \[dB\].
    pub snr_threshold_db: f64,
    /// Target pose and platform attitude sampling: `per_row_linear` (exact at the first and last pixel
    /// of each row, linear in between; error ≲ ω²Δt²/8 per row) or `per_pixel` (exact, slower).
    pub pose_sampling: String,
    /// Platform attitude: `profile` (the scenario's roll/pitch/yaw profile) or `imu` (sensor_msgs/Imu
    /// on `imu_topic`).
    pub attitude_source: String,
    /// Imu topic used when `attitude_source` is `imu` (relative names resolve in the node namespace).
    pub imu_topic: String,
    /// With `attitude_source: imu`, how long beyond the newest Imu sample (or before the oldest) the
    /// platform attitude is extrapolated with the sample's angular velocity \[s\], (0, 3600]. Frames
    /// farther out hold the attitude reached at this limit and are counted as `imu.stale` (WARN) in
    /// `/diagnostics`.
    pub imu_timeout_s: f64,
    /// With `attitude_source: imu`, an Imu sample older than the newest held by more than this \[s\]
    /// is taken as a clock jump (restarted IMU, looping bag, or a sample stamped in the future
    /// before it): the attitude track restarts from it, counted as `imu.track_reset` (WARN) in
    /// `/diagnostics`. A sample less out of order is refused (`rejected.imu.invalid`). (0, 1e6].
    pub imu_clock_jump_s: f64,
    /// Scanner mount in base_link: xyz \[m\] (URDF fixed joint `scanner_joint`).
    pub scanner_mount_xyz_m: Vec<f64>,
    /// Scanner mount in base_link: roll, pitch, yaw \[rad\].
    pub scanner_mount_rpy_rad: Vec<f64>,
    /// Publish `/fts/scanner/points` (built only in frames when it has a subscriber; the others
    /// are counted as `unsubscribed./fts/scanner/points` in `/diagnostics`).
    pub publish_points: bool,
    /// Publish TF (odom → base_link, base_link → scanner_link → scanner_optical_frame,
    /// scanner_optical_frame → target_truth).
    pub publish_tf: bool,
    /// Frame names.
    pub frames: FrameParams,
    /// Link budget and detector.
    pub radiometry: Radiometry,
    /// Modulation table.
    pub modulation: ModulationParams,
}

impl Default for ScannerParams {
    fn default() -> Self {
        ScannerParams {
            scenario_file: "config/scenarios/docking_approach.yaml".into(),
            width: 256,
            height: 256,
            fov_azimuth_rad: 20f64.to_radians(),
            fov_elevation_rad: 20f64.to_radians(),
            frame_rate_hz: 10.0,
            scan_duty: 0.9,
            line_duty: 0.9,
            seed: 1,
            chord_error_m: 5e-4,
            min_range_m: 0.3,
            max_range_m: 10_000.0,
            snr_threshold_db: 20.0,
            pose_sampling: "per_row_linear".into(),
            attitude_source: "profile".into(),
            imu_topic: "platform/imu".into(),
            imu_timeout_s: crate::motion::DEFAULT_IMU_TIMEOUT_S,
            imu_clock_jump_s: crate::motion::DEFAULT_IMU_CLOCK_JUMP_S,
            scanner_mount_xyz_m: vec![0.60, 0.0, 0.45],
            scanner_mount_rpy_rad: vec![0.0, 0.0, 0.0],
            publish_points: true,
            publish_tf: true,
            frames: FrameParams::default(),
            radiometry: Radiometry::default(),
            modulation: ModulationParams::default(),
        }
    }
}

fn range_check(
    name: &str,
    v: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
    allowed: &str,
) -> Result<(), ScannerError> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        Ok(())
    } else {
        Err(invalid(name, v, allowed))
    }
}

impl ScannerParams {
    /// Check every parameter; the error names the parameter, its value and the allowed range.
    pub fn validate(&self) -> Result<(), ScannerError> {
        if self.scenario_file.trim().is_empty() {
            return Err(invalid("scenario_file", "''", "must name a scenario file"));
        }
        for (n, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=4096).contains(&v) {
                return Err(invalid(n, v, "must be in 1..=4096"));
            }
        }
        let pi = std::f64::consts::PI;
        range_check(
            "fov_azimuth_rad",
            self.fov_azimuth_rad,
            0.0,
            pi,
            true,
            "must be in (0, π]",
        )?;
        range_check(
            "fov_elevation_rad",
            self.fov_elevation_rad,
            0.0,
            pi,
            true,
            "must be in (0, π]",
        )?;
        range_check(
            "frame_rate_hz",
            self.frame_rate_hz,
            0.001,
            1000.0,
            false,
            "must be in [0.001, 1000]",
        )?;
        range_check(
            "scan_duty",
            self.scan_duty,
            0.0,
            1.0,
            true,
            "must be in (0, 1]",
        )?;
        range_check(
            "line_duty",
            self.line_duty,
            0.0,
            1.0,
            true,
            "must be in (0, 1]",
        )?;
        range_check(
            "chord_error_m",
            self.chord_error_m,
            0.0,
            0.1,
            true,
            "must be in (0, 0.1]",
        )?;
        range_check(
            "min_range_m",
            self.min_range_m,
            0.0,
            1e6,
            false,
            "must be in [0, 1e6]",
        )?;
        range_check(
            "max_range_m",
            self.max_range_m,
            self.min_range_m,
            1e7,
            true,
            "must be in (min_range_m, 1e7]",
        )?;
        range_check(
            "snr_threshold_db",
            self.snr_threshold_db,
            -50.0,
            100.0,
            false,
            "must be in [-50, 100]",
        )?;
        if !["per_row_linear", "per_pixel"].contains(&self.pose_sampling.as_str()) {
            return Err(invalid(
                "pose_sampling",
                &self.pose_sampling,
                "must be `per_row_linear` or `per_pixel`",
            ));
        }
        if !["profile", "imu"].contains(&self.attitude_source.as_str()) {
            return Err(invalid(
                "attitude_source",
                &self.attitude_source,
                "must be `profile` or `imu`",
            ));
        }
        if self.attitude_source == "imu" && self.imu_topic.trim().is_empty() {
            return Err(invalid(
                "imu_topic",
                "''",
                "must name a topic when attitude_source is `imu`",
            ));
        }
        range_check(
            "imu_timeout_s",
            self.imu_timeout_s,
            0.0,
            3600.0,
            true,
            "must be in (0, 3600] s",
        )?;
        range_check(
            "imu_clock_jump_s",
            self.imu_clock_jump_s,
            0.0,
            1e6,
            true,
            "must be in (0, 1e6] s",
        )?;
        for (n, v) in [
            ("scanner_mount_xyz_m", &self.scanner_mount_xyz_m),
            ("scanner_mount_rpy_rad", &self.scanner_mount_rpy_rad),
        ] {
            if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                return Err(invalid(n, format!("{v:?}"), "must be 3 finite numbers"));
            }
        }
        let f = &self.frames;
        for (n, v) in [
            ("frames.odom", &f.odom),
            ("frames.base_link", &f.base_link),
            ("frames.scanner_link", &f.scanner_link),
            ("frames.optical", &f.optical),
            ("frames.target_truth", &f.target_truth),
        ] {
            if v.trim().is_empty() {
                return Err(invalid(n, "''", "must not be empty"));
            }
            // tf2 refuses frame ids with a leading '/' (REP-105 names are bare) or spaces.
            if v.starts_with('/') || v.chars().any(char::is_whitespace) {
                return Err(invalid(
                    n,
                    format!("'{v}'"),
                    "must be a tf2 frame id (no leading '/', no spaces)",
                ));
            }
        }
        let r = &self.radiometry;
        for (n, v, lo, hi, open) in [
            ("radiometry.laser_power_w", r.laser_power_w, 0.0, 1e4, true),
            (
                "radiometry.aperture_diameter_m",
                r.aperture_diameter_m,
                0.0,
                10.0,
                true,
            ),
            (
                "radiometry.optics_efficiency",
                r.optics_efficiency,
                0.0,
                1.0,
                true,
            ),
            (
                "radiometry.responsivity_a_w",
                r.responsivity_a_w,
                0.0,
                10.0,
                true,
            ),
            ("radiometry.apd_gain", r.apd_gain, 0.0, 1e4, true),
            (
                "radiometry.excess_noise_factor",
                r.excess_noise_factor,
                1.0,
                1e3,
                false,
            ),
            (
                "radiometry.nep_w_sqrt_hz",
                r.nep_w_sqrt_hz,
                0.0,
                1e-6,
                false,
            ),
            (
                "radiometry.noise_bandwidth_hz",
                r.noise_bandwidth_hz,
                0.0,
                1e10,
                false,
            ),
            (
                "radiometry.solar_irradiance_w_m2_nm",
                r.solar_irradiance_w_m2_nm,
                0.0,
                100.0,
                false,
            ),
            (
                "radiometry.filter_bandwidth_nm",
                r.filter_bandwidth_nm,
                0.0,
                1e3,
                false,
            ),
            (
                "radiometry.receiver_ifov_rad",
                r.receiver_ifov_rad,
                0.0,
                1.0,
                true,
            ),
        ] {
            let allowed = format!("must be in {}{lo}, {hi}]", if open { "(" } else { "[" });
            range_check(n, v, lo, hi, open, &allowed)?;
        }
        let m = &self.modulation;
        let n = m.names.len();
        if n == 0 {
            return Err(invalid(
                "modulation.names",
                "[]",
                "at least one modulation mode is needed",
            ));
        }
        for (name, len) in [
            ("modulation.fine_frequency_hz", m.fine_frequency_hz.len()),
            (
                "modulation.coarse_frequency_hz",
                m.coarse_frequency_hz.len(),
            ),
            ("modulation.band_min_m", m.band_min_m.len()),
            ("modulation.band_max_m", m.band_max_m.len()),
        ] {
            if len != n {
                return Err(invalid(
                    name,
                    format!("{len} entries"),
                    &format!("must have one entry per mode ({n}, as modulation.names)"),
                ));
            }
        }
        for k in 0..n {
            let (f, c) = (m.fine_frequency_hz[k], m.coarse_frequency_hz[k]);
            range_check(
                &format!("modulation.fine_frequency_hz[{k}]"),
                f,
                0.0,
                1e10,
                true,
                "must be in (0, 1e10] Hz",
            )?;
            if !(c == 0.0 || (c.is_finite() && c > 0.0 && c < f)) {
                return Err(invalid(
                    &format!("modulation.coarse_frequency_hz[{k}]"),
                    c,
                    "must be 0 (single frequency) or in (0, fine_frequency_hz)",
                ));
            }
            let (lo, hi) = (m.band_min_m[k], m.band_max_m[k]);
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
                return Err(invalid(
                    &format!("modulation.band_min_m[{k}]/band_max_m[{k}]"),
                    format!("[{lo}, {hi}]"),
                    "must satisfy 0 ≤ band_min_m < band_max_m",
                ));
            }
            if m.names[k].trim().is_empty()
                || m.names[..k].contains(&m.names[k])
                || m.names[k] == "auto"
            {
                return Err(invalid(
                    &format!("modulation.names[{k}]"),
                    &m.names[k],
                    "must be non-empty, unique and not `auto`",
                ));
            }
        }
        if m.mode != "auto" && !m.names.contains(&m.mode) {
            return Err(invalid(
                "modulation.mode",
                &m.mode,
                &format!("must be `auto` or one of {:?}", m.names),
            ));
        }
        Ok(())
    }
}
