//! Obstacle-avoidance evaluation (paper section 5), in-process and deterministic: the scanner
//! simulator's frames go into the `obstacle_avoidance` library (occupancy with ray clearing, then
//! the full-arm check at the robot's joint state), and each check is compared with the **true**
//! clearance: the exact distance from every arm link's collision shapes to every scenario object's
//! triangle mesh (the geometry the simulator renders), in `base_link` at the frame's stamp.
//!
//! Reported: the error of the reported minimum clearance against the true one (voxel
//! quantisation bounds it: a surface point can lie anywhere in its voxel, so the reported distance
//! may be up to one voxel diagonal short; it can be long only where the closest part is unseen),
//! when the true gap first fell inside the warning and stop margins against when the check first
//! said so, stop raised before contact, stops raised with a true gap well outside the stop margin,
//! and the insertion and check times.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use nalgebra::{Isometry3, Translation3};
use obstacle_avoidance::{ClearanceStatus, ObstacleAvoidance, RangeScan};
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};

use crate::pipeline::median_p99;

/// What to run.
#[derive(Clone, Debug)]
pub struct ObstacleEvalConfig {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Frames to run.
    pub frames: usize,
    /// Scanner parameters (`scenario_file` is replaced by `scenario`).
    pub scanner: ScannerParams,
    /// obstacle_avoidance parameters (`urdf_path` is searched upwards from `root`).
    pub obstacles: obstacle_avoidance::Params,
    /// Directory the URDF search starts from (the repository root).
    pub root: PathBuf,
}

/// One check against the truth.
#[derive(Clone, Debug)]
pub struct ObstacleSample {
    /// Frame stamp on the simulator clock [s].
    pub t_s: f64,
    /// Reported minimum clearance of any link to occupied space [m] (+inf: nothing in range).
    pub reported_m: f64,
    /// True minimum clearance of any link to any scenario object [m].
    pub true_m: f64,
    /// Link with the true minimum.
    pub true_link: String,
    /// Scenario object with the true minimum.
    pub true_object: String,
    /// Worst reported status over the links (occupancy only, not self-collision).
    pub status: ClearanceStatus,
    /// The check's stop flag (includes self-collision).
    pub stop: bool,
}

/// The run.
#[derive(Clone, Debug, Default)]
pub struct ObstacleEval {
    /// One per frame.
    pub samples: Vec<ObstacleSample>,
    /// Wall time of each scan insertion [s].
    pub insert_s: Vec<f64>,
    /// Wall time of each full-arm check [s].
    pub check_s: Vec<f64>,
    /// Returns inserted per scan.
    pub points: Vec<u64>,
    /// Warning margin [m].
    pub warning_margin_m: f64,
    /// Stop margin [m].
    pub stop_margin_m: f64,
    /// Voxel edge [m].
    pub voxel_m: f64,
    /// Query radius of the check [m] (farther obstacles are reported at +inf).
    pub query_radius_m: f64,
}

/// Runs the scenario through the scanner simulator and the obstacle library.
pub fn run_obstacles(cfg: &ObstacleEvalConfig) -> anyhow::Result<ObstacleEval> {
    let scenario = Scenario::load(&cfg.scenario)
        .with_context(|| format!("loading {}", cfg.scenario.display()))?;
    let mut scanner = cfg.scanner.clone();
    scanner.scenario_file = cfg.scenario.display().to_string();
    let names: Vec<String> = scenario.objects.iter().map(|o| o.name.clone()).collect();
    let mut sim = Simulator::new(scanner.clone(), scenario)?;
    let mut node = ObstacleAvoidance::load(cfg.obstacles.clone(), &cfg.root, &[])
        .context("loading the robot for obstacle_avoidance")?;
    let period = 1.0 / scanner.frame_rate_hz;
    let p = node.params().clone();
    let mut out = ObstacleEval {
        warning_margin_m: p.warning_margin_m,
        stop_margin_m: p.stop_margin_m,
        voxel_m: p.voxel_size_m,
        query_radius_m: p.query_radius_m,
        ..Default::default()
    };
    for k in 0..cfg.frames {
        let frame = sim.generate(k as f64 * period);
        let scan = RangeScan {
            width: frame.raster.width,
            height: frame.raster.height,
            range_m: &frame.range_m,
            range_sigma_m: Some(&frame.range_sigma_m),
            column_azimuth_rad: &frame.raster.column_azimuth_rad,
            row_elevation_rad: &frame.raster.row_elevation_rad,
            row_reference_from_scanner: &frame.row_reference_from_scanner,
            stamp_s: frame.stamp_s,
        };
        let t0 = Instant::now();
        let st = node
            .insert_scan(&scan)
            .with_context(|| format!("inserting frame {k}"))?;
        let t1 = Instant::now();
        let report = node.report();
        let t2 = Instant::now();
        out.insert_s.push((t1 - t0).as_secs_f64());
        out.check_s.push((t2 - t1).as_secs_f64());
        out.points.push(st.hits);

        // Truth at the stamp, in base_link (base_link sits at the odom origin and only rotates).
        let base_from_odom =
            Isometry3::from_parts(Translation3::identity(), frame.odom_from_base_link).inverse();
        let poses = node.link_poses();
        let placed = node.checker().placed_links(&poses);
        let model = node.checker().model();
        let (mut true_m, mut true_link, mut true_object) = (f64::INFINITY, String::new(), "");
        for (i, name) in names.iter().enumerate() {
            // The true geometry: each object's mesh as the simulator renders it.
            let Some(mesh) = sim.object_mesh(i) else {
                continue;
            };
            let iso: Isometry3<f32> =
                (base_from_odom * sim.odom_from_object(i, frame.stamp_s)).cast();
            for (l, pl) in &placed {
                for (shape_iso, shape) in &pl.shapes {
                    let d = parry3d::query::distance(shape_iso, *shape, &iso, mesh)
                        .map_err(|e| anyhow::anyhow!("true distance: {e:?}"))?
                        as f64;
                    if d < true_m {
                        true_m = d;
                        true_link = model.links()[*l].name.clone();
                        true_object = name;
                    }
                }
            }
        }
        let reported = report
            .links
            .iter()
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        out.samples.push(ObstacleSample {
            t_s: frame.stamp_s,
            reported_m: reported.map(|l| l.distance_m).unwrap_or(f64::INFINITY),
            true_m,
            true_link,
            true_object: true_object.to_string(),
            status: report
                .links
                .iter()
                .map(|l| l.status)
                .max()
                .unwrap_or(ClearanceStatus::Clear),
            stop: report.stop,
        });
    }
    Ok(out)
}

fn first(
    samples: &[ObstacleSample],
    pred: impl Fn(&ObstacleSample) -> bool,
) -> Option<&ObstacleSample> {
    samples.iter().find(|s| pred(s))
}

impl ObstacleEval {
    /// Frames up to (excluding) the first true contact: after it the objects pass through the arm
    /// in the simulation (nothing moves the arm away), which says nothing about the check.
    pub fn before_contact(&self) -> &[ObstacleSample] {
        let n = self
            .samples
            .iter()
            .position(|s| s.true_m <= 0.0)
            .unwrap_or(self.samples.len());
        &self.samples[..n]
    }

    /// Reported − true clearance [m] over the checks before contact where the true gap is inside
    /// the query radius minus one voxel diagonal (so the obstacle must be reported).
    pub fn clearance_errors(&self) -> Vec<f64> {
        let diag = self.voxel_m * 3f64.sqrt();
        self.before_contact()
            .iter()
            .filter(|s| s.true_m < self.query_radius_m - diag)
            .map(|s| s.reported_m - s.true_m)
            .collect()
    }

    /// Checks that raised stop although the true gap exceeded the stop margin by more than one
    /// voxel diagonal (more than quantisation explains).
    pub fn false_stops(&self) -> usize {
        let diag = self.voxel_m * 3f64.sqrt();
        self.before_contact()
            .iter()
            .filter(|s| s.stop && s.true_m > self.stop_margin_m + diag)
            .count()
    }

    /// Checks with the true gap inside the stop margin that did not raise stop.
    pub fn missed_stops(&self) -> usize {
        self.before_contact()
            .iter()
            .filter(|s| !s.stop && s.true_m < self.stop_margin_m)
            .count()
    }

    /// Summary lines for the console and the report.
    pub fn lines(&self) -> Vec<String> {
        let mut v = Vec::new();
        let n = self.samples.len();
        let err = self.clearance_errors();
        if err.is_empty() {
            v.push(format!(
                "obstacles: {n} checks; no object came within the query radius ({:.2} m) of the arm",
                self.query_radius_m
            ));
        } else {
            let finite: Vec<f64> = err.iter().copied().filter(|e| e.is_finite()).collect();
            let abs: Vec<f64> = finite.iter().map(|e| e.abs()).collect();
            let (med, p99) = median_p99(&abs);
            let max = abs.iter().copied().fold(0.0, f64::max);
            let bias = finite.iter().sum::<f64>() / finite.len().max(1) as f64;
            v.push(format!(
                "obstacles: {} checks with an object within {:.2} m of the arm (before contact): |reported - true| clearance median {:.1} mm, p99 {:.1} mm, max {:.1} mm, mean {:+.1} mm; {} not reported at all",
                err.len(),
                self.query_radius_m,
                med * 1e3,
                p99 * 1e3,
                max * 1e3,
                bias * 1e3,
                err.len() - finite.len()
            ));
        }
        let s = &self.samples;
        let warn_true = first(s, |x| x.true_m < self.warning_margin_m);
        let warn_rep = first(s, |x| x.status >= ClearanceStatus::Warning);
        let stop_true = first(s, |x| x.true_m < self.stop_margin_m);
        let stop_rep = first(s, |x| x.stop);
        let contact = first(s, |x| x.true_m <= 0.0);
        let at = |x: Option<&ObstacleSample>| {
            x.map(|x| {
                format!(
                    "t = {:.1} s (true gap {:.3} m, {} / {})",
                    x.t_s, x.true_m, x.true_link, x.true_object
                )
            })
            .unwrap_or_else(|| "never".into())
        };
        v.push(format!(
            "obstacles: true gap < warning margin {:.2} m at {}; warning reported at {}",
            self.warning_margin_m,
            at(warn_true),
            at(warn_rep)
        ));
        v.push(format!(
            "obstacles: true gap < stop margin {:.2} m at {}; stop raised at {}; contact at {}",
            self.stop_margin_m,
            at(stop_true),
            at(stop_rep),
            at(contact)
        ));
        let verdict = match (stop_rep, contact) {
            (Some(a), Some(c)) if a.t_s < c.t_s => {
                format!("PASS (stop {:.1} s before contact)", c.t_s - a.t_s)
            }
            (Some(_), Some(_)) | (None, Some(_)) => "FAIL (contact before stop)".to_string(),
            (_, None) => "no contact in the run".to_string(),
        };
        v.push(format!(
            "obstacles: stop before contact: {verdict}; false stops {} (true gap > stop margin + voxel diagonal), missed stops {} (true gap < stop margin, no stop)",
            self.false_stops(),
            self.missed_stops()
        ));
        let (im, ip) = median_p99(&self.insert_s);
        let (cm, cp) = median_p99(&self.check_s);
        let pts = {
            let mut p = self.points.clone();
            p.sort_unstable();
            p.get(p.len() / 2).copied().unwrap_or(0)
        };
        v.push(format!(
            "obstacles: insertion median {:.2} ms (p99 {:.2} ms, {pts} returns per scan), full-arm check median {:.3} ms (p99 {:.3} ms)",
            im * 1e3,
            ip * 1e3,
            cm * 1e3,
            cp * 1e3
        ));
        v
    }
}

/// Whether a scenario has objects besides the target (something for the obstacle check).
pub fn has_obstacles(scenario: &Path) -> anyhow::Result<bool> {
    let s = Scenario::load(scenario).with_context(|| format!("loading {}", scenario.display()))?;
    Ok(s.objects.len() > 1)
}
