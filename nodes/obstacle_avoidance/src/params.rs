//! Parameters of the obstacle_avoidance node (`config/obstacle_avoidance.yaml`, key
//! `obstacle_avoidance: ros__parameters:`), validated once into the library configurations.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::checker::CheckConfig;
use crate::error::{Error, Result};
use crate::occupancy::OccupancyConfig;

/// Every parameter, with its unit and default. The same struct is what `ros2 param` shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Robot URDF file (expanded, not xacro). Relative paths are taken from the working directory,
    /// then from the directories above it. Default `urdf/fts_telerobot.urdf`.
    pub urdf_path: String,
    /// Extra `package://` locations as `name=/path/to/package` entries (empty strings are ignored, so
    /// a YAML file can write `[""]` for "none"). Default empty.
    pub package_paths: Vec<String>,
    /// Report frame and occupancy frame: a link of the URDF. Default `base_link`.
    pub base_frame: String,
    /// Frame of the range images: a link of the URDF. Default `scanner_optical_frame`.
    pub scanner_frame: String,

    /// Voxel edge [m], 0.01..=0.5. Default 0.05.
    pub voxel_size_m: f64,
    /// Returns closer than this are ignored [m], >= 0. Default 0.3.
    pub min_range_m: f64,
    /// Rays are integrated (hits and free space) up to this range [m], > min_range_m, <= 100. Default 6.0.
    pub max_integration_range_m: f64,
    /// Returns with a larger 1-sigma range noise are ignored [m], > 0. Default 0.10.
    pub max_range_sigma_m: f64,
    /// Free space stops this many range sigmas before a return, 0..=5. Default 2.0.
    pub clearing_sigma_factor: f64,
    /// One clearing ray per end voxel and scan (OctoMap's `discretize`): a return ending in a
    /// voxel already hit in the same scan casts no ray of its own (image border exempt); ~1 % of
    /// the free cells are cleared one scan later. false: every return clears its whole ray.
    /// Default true.
    pub discretize: bool,
    /// Bracketed start [voxels], 0..=1 (0: off). Rays are cleared coarse to fine; a finer ray
    /// starts where the already cleared coarser rays bracketing it in the image (two or four
    /// neighbours) are this many voxels apart, never beyond where the shortest of them ends: up to
    /// there they crossed its cells. Cells whose corner only the finer ray clips are cleared one
    /// scan later (<= 0.05 % of the free cells measured at 1 voxel). Default 1.0.
    pub bracketed_start_voxels: f64,
    /// Occupancy probability after a hit, (0.5, 1). Default 0.7.
    pub hit_probability: f64,
    /// Occupancy probability after a miss, (0, 0.5). Default 0.4.
    pub miss_probability: f64,
    /// Lower clamp of the occupancy probability, (0, miss_probability). Default 0.12.
    pub clamp_min_probability: f64,
    /// Upper clamp of the occupancy probability, (hit_probability, 1). Default 0.97.
    pub clamp_max_probability: f64,
    /// A cell is occupied above this probability, [0.5, clamp_max_probability). Default 0.5.
    pub occupied_probability: f64,
    /// Time constant of the decay of cells not re-observed towards unknown [s]; 0 disables decay.
    /// Default 30.
    pub decay_time_constant_s: f64,
    /// Memory bound: maximum number of 8x8x8-voxel bricks (4 KiB each), 64..=1_000_000. Default 16384.
    pub max_bricks: u32,
    /// Padding of the robot's collision shapes for removing returns on the robot [m], 0..=0.5.
    /// Default 0.05.
    pub self_filter_padding_m: f64,

    /// Warning margin to occupied space [m], > stop_margin_m. Default 0.30.
    pub warning_margin_m: f64,
    /// Stop margin to occupied space [m], > 0. Default 0.10.
    pub stop_margin_m: f64,
    /// Warning margin between links of the robot [m], > self_stop_margin_m. Default 0.10.
    pub self_warning_margin_m: f64,
    /// Stop margin between links of the robot [m], > 0. Default 0.03.
    pub self_stop_margin_m: f64,
    /// Obstacles farther than this are reported at +inf [m], >= warning_margin_m, <= 10. Default 1.0.
    pub query_radius_m: f64,
    /// Check self-collision (arm against arm and body). Default true.
    pub self_collision: bool,
    /// Treat unknown space inside the workspace box as occupied. Default false.
    pub unknown_as_occupied: bool,
    /// Workspace box minimum corner in base_frame [m], for unknown_as_occupied. Default [-1.0, -2.5, -2.0].
    pub workspace_min_m: Vec<f64>,
    /// Workspace box maximum corner in base_frame [m]. Default [3.5, 2.5, 2.5].
    pub workspace_max_m: Vec<f64>,
    /// Trajectories needing more samples than this are refused, 1..=1_000_000. Default 20000.
    pub max_trajectory_samples: u32,

    /// Rate of obstacle reports, stop and markers [Hz], 0.1..=200. Default 10.
    pub report_rate_hz: f64,
    /// Most occupied voxels drawn in the markers, 0..=1_000_000. Default 20000.
    pub marker_max_voxels: u32,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            urdf_path: "urdf/fts_telerobot.urdf".into(),
            package_paths: Vec::new(),
            base_frame: "base_link".into(),
            scanner_frame: "scanner_optical_frame".into(),
            voxel_size_m: 0.05,
            min_range_m: 0.3,
            max_integration_range_m: 6.0,
            max_range_sigma_m: 0.10,
            clearing_sigma_factor: 2.0,
            hit_probability: 0.7,
            miss_probability: 0.4,
            clamp_min_probability: 0.12,
            clamp_max_probability: 0.97,
            occupied_probability: 0.5,
            decay_time_constant_s: 30.0,
            discretize: true,
            bracketed_start_voxels: 1.0,
            max_bricks: 16384,
            self_filter_padding_m: 0.05,
            warning_margin_m: 0.30,
            stop_margin_m: 0.10,
            self_warning_margin_m: 0.10,
            self_stop_margin_m: 0.03,
            query_radius_m: 1.0,
            self_collision: true,
            unknown_as_occupied: false,
            workspace_min_m: vec![-1.0, -2.5, -2.0],
            workspace_max_m: vec![3.5, 2.5, 2.5],
            max_trajectory_samples: 20_000,
            report_rate_hz: 10.0,
            marker_max_voxels: 20_000,
        }
    }
}

fn check(ok: bool, name: &'static str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value: value.to_string(),
            allowed: allowed.to_owned(),
        })
    }
}

fn in_range(v: f64, lo: f64, hi: f64) -> bool {
    v.is_finite() && v >= lo && v <= hi
}

impl Params {
    /// Parses the `obstacle_avoidance: ros__parameters:` section of a YAML document (missing keys take
    /// their defaults; unknown keys are errors).
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Section {
            #[serde(rename = "ros__parameters")]
            ros_parameters: Params,
        }
        #[derive(Deserialize)]
        struct File {
            obstacle_avoidance: Section,
        }
        let f: File = serde_yaml_ng::from_str(text).map_err(|e| Error::ParameterFile {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        f.obstacle_avoidance.ros_parameters.validate()?;
        Ok(f.obstacle_avoidance.ros_parameters)
    }

    /// Checks every parameter against its allowed range.
    pub fn validate(&self) -> Result<()> {
        check(
            !self.urdf_path.is_empty(),
            "urdf_path",
            "\"\"",
            "the name of a URDF file",
        )?;
        for p in &self.package_paths {
            check(
                p.is_empty()
                    || p.split_once('=')
                        .is_some_and(|(n, d)| !n.is_empty() && !d.is_empty()),
                "package_paths",
                p,
                "entries must be name=/path (empty entries are ignored)",
            )?;
        }
        check(
            !self.base_frame.is_empty(),
            "base_frame",
            "\"\"",
            "the name of a URDF link",
        )?;
        check(
            !self.scanner_frame.is_empty(),
            "scanner_frame",
            "\"\"",
            "the name of a URDF link",
        )?;
        check(
            in_range(self.voxel_size_m, 0.01, 0.5),
            "voxel_size_m",
            self.voxel_size_m,
            "0.01..=0.5 m",
        )?;
        check(
            in_range(self.min_range_m, 0.0, 100.0),
            "min_range_m",
            self.min_range_m,
            "0..=100 m",
        )?;
        check(
            in_range(self.max_integration_range_m, 0.0, 100.0)
                && self.max_integration_range_m > self.min_range_m,
            "max_integration_range_m",
            self.max_integration_range_m,
            "> min_range_m and <= 100 m",
        )?;
        check(
            self.max_range_sigma_m.is_finite() && self.max_range_sigma_m > 0.0,
            "max_range_sigma_m",
            self.max_range_sigma_m,
            "> 0 m",
        )?;
        check(
            in_range(self.bracketed_start_voxels, 0.0, 1.0),
            "bracketed_start_voxels",
            self.bracketed_start_voxels,
            "0..=1 voxels (0: off)",
        )?;
        check(
            in_range(self.clearing_sigma_factor, 0.0, 5.0),
            "clearing_sigma_factor",
            self.clearing_sigma_factor,
            "0..=5",
        )?;
        check(
            self.hit_probability > 0.5 && self.hit_probability < 1.0,
            "hit_probability",
            self.hit_probability,
            "(0.5, 1)",
        )?;
        check(
            self.miss_probability > 0.0 && self.miss_probability < 0.5,
            "miss_probability",
            self.miss_probability,
            "(0, 0.5)",
        )?;
        check(
            self.clamp_min_probability > 0.0 && self.clamp_min_probability < self.miss_probability,
            "clamp_min_probability",
            self.clamp_min_probability,
            "(0, miss_probability)",
        )?;
        check(
            self.clamp_max_probability > self.hit_probability && self.clamp_max_probability < 1.0,
            "clamp_max_probability",
            self.clamp_max_probability,
            "(hit_probability, 1)",
        )?;
        check(
            self.occupied_probability >= 0.5
                && self.occupied_probability < self.clamp_max_probability,
            "occupied_probability",
            self.occupied_probability,
            "[0.5, clamp_max_probability)",
        )?;
        check(
            in_range(self.decay_time_constant_s, 0.0, 1e6),
            "decay_time_constant_s",
            self.decay_time_constant_s,
            "0 (no decay) ..= 1e6 s",
        )?;
        check(
            (64..=1_000_000).contains(&self.max_bricks),
            "max_bricks",
            self.max_bricks,
            "64..=1000000",
        )?;
        check(
            in_range(self.self_filter_padding_m, 0.0, 0.5),
            "self_filter_padding_m",
            self.self_filter_padding_m,
            "0..=0.5 m",
        )?;
        check(
            self.stop_margin_m.is_finite() && self.stop_margin_m > 0.0,
            "stop_margin_m",
            self.stop_margin_m,
            "> 0 m",
        )?;
        check(
            self.warning_margin_m.is_finite() && self.warning_margin_m > self.stop_margin_m,
            "warning_margin_m",
            self.warning_margin_m,
            "> stop_margin_m",
        )?;
        check(
            self.self_stop_margin_m.is_finite() && self.self_stop_margin_m > 0.0,
            "self_stop_margin_m",
            self.self_stop_margin_m,
            "> 0 m",
        )?;
        check(
            self.self_warning_margin_m.is_finite()
                && self.self_warning_margin_m > self.self_stop_margin_m,
            "self_warning_margin_m",
            self.self_warning_margin_m,
            "> self_stop_margin_m",
        )?;
        check(
            in_range(self.query_radius_m, self.warning_margin_m, 10.0),
            "query_radius_m",
            self.query_radius_m,
            "warning_margin_m..=10 m",
        )?;
        for (name, v) in [
            ("workspace_min_m", &self.workspace_min_m),
            ("workspace_max_m", &self.workspace_max_m),
        ] {
            check(
                v.len() == 3 && v.iter().all(|x| x.is_finite()),
                name,
                format!("{v:?}"),
                "three finite numbers [x, y, z] in m",
            )?;
        }
        check(
            self.workspace_min_m
                .iter()
                .zip(&self.workspace_max_m)
                .all(|(a, b)| a < b),
            "workspace_max_m",
            format!("{:?}", self.workspace_max_m),
            "each component > workspace_min_m",
        )?;
        check(
            (1..=1_000_000).contains(&self.max_trajectory_samples),
            "max_trajectory_samples",
            self.max_trajectory_samples,
            "1..=1000000",
        )?;
        check(
            in_range(self.report_rate_hz, 0.1, 200.0),
            "report_rate_hz",
            self.report_rate_hz,
            "0.1..=200 Hz",
        )?;
        check(
            self.marker_max_voxels <= 1_000_000,
            "marker_max_voxels",
            self.marker_max_voxels,
            "0..=1000000",
        )?;
        Ok(())
    }

    /// The occupancy configuration.
    pub fn occupancy_config(&self) -> OccupancyConfig {
        OccupancyConfig::from_probabilities(
            self.voxel_size_m,
            self.min_range_m,
            self.max_integration_range_m,
            self.max_range_sigma_m,
            self.clearing_sigma_factor,
            self.hit_probability,
            self.miss_probability,
            self.clamp_min_probability,
            self.clamp_max_probability,
            self.occupied_probability,
            self.decay_time_constant_s,
            self.max_bricks as usize,
        )
        .with_discretize(self.discretize)
        .with_bracketed_start(self.bracketed_start_voxels as f32)
    }

    /// The check configuration (trajectory samples: no link point moves more than half a voxel).
    pub fn check_config(&self) -> CheckConfig {
        CheckConfig {
            warning_margin_m: self.warning_margin_m,
            stop_margin_m: self.stop_margin_m,
            self_warning_margin_m: self.self_warning_margin_m,
            self_stop_margin_m: self.self_stop_margin_m,
            query_radius_m: self.query_radius_m,
            self_collision: self.self_collision,
            max_trajectory_samples: self.max_trajectory_samples as usize,
            max_sample_motion_m: self.voxel_size_m / 2.0,
        }
    }

    /// `package_paths` as (name, dir) pairs (validated).
    pub fn packages(&self) -> Vec<(String, String)> {
        self.package_paths
            .iter()
            .filter_map(|p| p.split_once('=').map(|(a, b)| (a.to_owned(), b.to_owned())))
            .collect()
    }
}
