//! The in-process evaluation pipeline: the same library calls, and the same message conversions,
//! as the five nodes, run frame by frame without DDS, deterministically (seeded simulator).
//!
//! Per frame: `scanner_driver` simulates the frame and converts it to its messages; segmentation
//! reads those messages and builds the feature map; model matching identifies and measures the
//! pose (tracking mode seeded by the filter's prediction whenever the filter has a valid estimate
//! with a measured attitude — what the model_matching node gets from `target/odometry`); the pose
//! filter takes the measurement; the filtered state at the frame stamp is compared with the
//! simulator's truth. Stage latencies are wall-clock times of each call.

use crate::report::{EstimateRecord, FrameImages, RunReport};
use crate::table1::{RelativeState, errors_symmetric, symmetry_group};
use anyhow::Context as _;
use fts_msgs::builtin_interfaces::Time;
use model_matching::coarse::{coarse_centroid, coarse_pose};
use model_matching::convert::{
    model_match_msg, pose_msg, range_frame_from_msgs, scene_from_feature_map,
};
use model_matching::{Matcher, Prediction};
use nalgebra::{Quaternion, Vector3};
use pose_kalman::{PlatformTransforms, PoseFilter, PoseMeasurement};
use scanner_driver::messages::frame_messages;
use scanner_driver::params::FrameParams;
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to run.
#[derive(Clone, Debug)]
pub struct PipelineConfig {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Frames to run.
    pub frames: usize,
    /// Scanner parameters (`scenario_file` is replaced by `scenario`).
    pub scanner: ScannerParams,
    /// Segmentation parameters.
    pub segmentation: segmentation::SegmentationParams,
    /// Model-matching parameters (`model_directory` is resolved against the working directory).
    pub matching: model_matching::MatchParams,
    /// Filter parameters.
    pub filter: pose_kalman::Params,
    /// Frame whose images go into the report.
    pub capture_frame: usize,
}

impl PipelineConfig {
    /// Defaults of every node for `scenario`, `frames` frames.
    pub fn new(scenario: impl Into<PathBuf>, frames: usize) -> Self {
        PipelineConfig {
            scenario: scenario.into(),
            frames,
            scanner: ScannerParams::default(),
            segmentation: segmentation::SegmentationParams::default(),
            matching: model_matching::MatchParams::default(),
            filter: pose_kalman::Params::default(),
            capture_frame: frames / 2,
        }
    }
}

/// Wall-clock latency of each stage, per frame [s].
#[derive(Clone, Debug, Default)]
pub struct StageLatency {
    /// Frame simulation and message conversion.
    pub scan: Vec<f64>,
    /// Segmentation (messages → feature map).
    pub segmentation: Vec<f64>,
    /// Model matching.
    pub matching: Vec<f64>,
    /// Filter update and output.
    pub filter: Vec<f64>,
    /// From the end of the scan to the filtered pose (segmentation + matching + filter).
    pub end_to_end: Vec<f64>,
}

/// Median and 99th percentile of a sample [s].
pub fn median_p99(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99))
}

/// One single-frame measurement's error vector and reported 1σ per axis (x, y, z [m]; rotation x,
/// y, z [rad]).
pub type AxisSample = (nalgebra::Vector6<f64>, nalgebra::Vector6<f64>);

/// Result of a run.
#[derive(Clone, Debug, Default)]
pub struct PipelineResult {
    /// Estimates against truth and the captured frame.
    pub report: RunReport,
    /// Stage latencies.
    pub latency: StageLatency,
    /// Frames run.
    pub frames: usize,
    /// Frames with a match.
    pub matched_frames: usize,
    /// Frames whose match named the true model.
    pub correct_identifications: usize,
    /// Measurements the filter rejected.
    pub rejected_measurements: usize,
    /// Frames the segmentation rejected (e.g. nothing valid in view).
    pub segmentation_failures: usize,
    /// Normalised estimation error squared of each single-frame pose measurement against truth
    /// (6 degrees of freedom: about 6 on average when the matcher's covariance is honest).
    pub measurement_nees: Vec<f64>,
    /// Single-frame measurement errors against truth: (position [m], attitude [rad]).
    pub measurement_errors: Vec<(f64, f64)>,
    /// Single-frame error vectors against truth (x, y, z [m]; rotation vector x, y, z [rad], scanner
    /// optical frame) with the reported 1σ of each axis (square roots of the covariance diagonal).
    pub measurement_error_axes: Vec<AxisSample>,
    /// Frames measured by the coarse centroid (no model match; position only).
    pub coarse_measurements: usize,
    /// NEES (3 dof: about 3 when honest) of each coarse centroid against the true target origin.
    pub coarse_nees: Vec<f64>,
    /// Position error of each coarse centroid [m].
    pub coarse_errors: Vec<f64>,
}

impl PipelineResult {
    /// Latency lines for the report.
    pub fn latency_lines(&self) -> Vec<String> {
        let l = &self.latency;
        let (nees_med, _) = median_p99(&self.measurement_nees);
        let mean_nees =
            self.measurement_nees.iter().sum::<f64>() / self.measurement_nees.len().max(1) as f64;
        let (pos_med, pos_p99) = median_p99(
            &self
                .measurement_errors
                .iter()
                .map(|e| e.0)
                .collect::<Vec<_>>(),
        );
        let (att_med, att_p99) = median_p99(
            &self
                .measurement_errors
                .iter()
                .map(|e| e.1)
                .collect::<Vec<_>>(),
        );
        let mut out = vec![format!(
            "frames {}, matched {}, correct identity {}, filter rejections {}, segmentation failures {}",
            self.frames,
            self.matched_frames,
            self.correct_identifications,
            self.rejected_measurements,
            self.segmentation_failures
        )];
        out.push(format!(
            "single-frame measurements: position error median {:.4} m (p99 {:.4}), attitude error median {:.3} deg (p99 {:.3}); NEES mean {:.1}, median {:.1} (honest covariance: 6, 5.3)",
            pos_med,
            pos_p99,
            att_med.to_degrees(),
            att_p99.to_degrees(),
            mean_nees,
            nees_med
        ));
        if !self.measurement_error_axes.is_empty() {
            let axis_median = |f: &dyn Fn(&AxisSample) -> f64| {
                median_p99(
                    &self
                        .measurement_error_axes
                        .iter()
                        .map(f)
                        .collect::<Vec<_>>(),
                )
                .0
            };
            let mean: Vec<f64> = (0..6).map(|i| axis_median(&|e| e.0[i])).collect();
            let sigma_med: Vec<f64> = (0..6).map(|i| axis_median(&|e| e.1[i])).collect();
            // Robust per-axis scale of error/sigma (median |z| / 0.6745): 1 for an honest sigma.
            let z_rms: Vec<f64> = (0..6)
                .map(|i| axis_median(&|e| (e.0[i] / e.1[i]).abs()) / 0.6745)
                .collect();
            out.push(format!(
                "single-frame error median (scanner x, y, z): position {:.2} {:.2} {:.2} mm, attitude {:.2} {:.2} {:.2} mrad; reported 1 sigma median {:.2} {:.2} {:.2} mm, {:.2} {:.2} {:.2} mrad; robust error/sigma scale {:.2} {:.2} {:.2}, {:.2} {:.2} {:.2} (honest: 1)",
                mean[0] * 1e3,
                mean[1] * 1e3,
                mean[2] * 1e3,
                mean[3] * 1e3,
                mean[4] * 1e3,
                mean[5] * 1e3,
                sigma_med[0] * 1e3,
                sigma_med[1] * 1e3,
                sigma_med[2] * 1e3,
                sigma_med[3] * 1e3,
                sigma_med[4] * 1e3,
                sigma_med[5] * 1e3,
                z_rms[0],
                z_rms[1],
                z_rms[2],
                z_rms[3],
                z_rms[4],
                z_rms[5],
            ));
        }
        if self.coarse_measurements > 0 {
            let (nees_med, _) = median_p99(&self.coarse_nees);
            let (err_med, err_p99) = median_p99(&self.coarse_errors);
            out.push(format!(
                "coarse centroid measurements {} (no model match, position only): error median {:.3} m (p99 {:.3}), NEES median {:.2} (3 dof, honest: 2.37)",
                self.coarse_measurements, err_med, err_p99, nees_med
            ));
        }
        for (name, v) in [
            ("scan (simulation + messages)", &l.scan),
            ("segmentation", &l.segmentation),
            ("model matching", &l.matching),
            ("pose filter", &l.filter),
            ("end of scan -> filtered pose", &l.end_to_end),
        ] {
            let (m, p) = median_p99(v);
            out.push(format!(
                "latency {name:<30} median {:8.3} ms   p99 {:8.3} ms",
                m * 1e3,
                p * 1e3
            ));
        }
        out
    }
}

fn measurement(
    m: &fts_msgs::geometry_msgs::PoseWithCovarianceStamped,
    equivalents: &[fts_msgs::geometry_msgs::Pose],
    odom_from_reference: Option<nalgebra::Isometry3<f64>>,
) -> PoseMeasurement {
    let to_pose = |p: &fts_msgs::geometry_msgs::Pose| pose_kalman::Pose {
        position_m: Vector3::new(p.position.x, p.position.y, p.position.z),
        orientation: Quaternion::new(
            p.orientation.w,
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
        ),
    };
    PoseMeasurement {
        stamp_s: m.header.stamp.as_secs_f64(),
        pose: to_pose(&m.pose.pose),
        covariance: m.pose.covariance,
        equivalent_poses: equivalents.iter().map(to_pose).collect(),
        odom_from_reference,
    }
}

/// What the pose_kalman node takes from `/tf`: the per-frame `odom → base_link` (and anything else whose
/// parent is the platform frame).
fn add_platform_tf(platform: &mut PlatformTransforms, tf: &fts_msgs::tf2_msgs::TFMessage) {
    for t in &tf.transforms {
        if let Some(iso) = t.transform.to_isometry() {
            let _ = platform.add_dynamic(
                t.header.stamp.as_secs_f64(),
                &t.header.frame_id,
                &t.child_frame_id,
                iso,
            );
        }
    }
}

fn truth_state(t: &scanner_driver::sim::TargetTruth) -> RelativeState {
    let q = t.optical_from_target.rotation;
    RelativeState {
        position_m: t.optical_from_target.translation.vector,
        velocity_mps: q * t.linear_velocity_m_s,
        attitude: q,
        body_rate_radps: t.angular_velocity_rad_s,
    }
}

fn estimate_state(e: &pose_kalman::Estimate) -> RelativeState {
    let (v_body, w, _) = e.body_twist();
    RelativeState {
        position_m: e.state.position_m,
        velocity_mps: e.state.attitude * v_body,
        attitude: e.state.attitude,
        body_rate_radps: w,
    }
}

/// Runs the pipeline.
pub fn run(cfg: &PipelineConfig) -> anyhow::Result<PipelineResult> {
    let scenario = Scenario::load(&cfg.scenario)
        .with_context(|| format!("loading {}", cfg.scenario.display()))?;
    let scenario_name = cfg
        .scenario
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario")
        .to_string();
    let true_model = scenario
        .objects
        .first()
        .map(|o| o.model.id.clone())
        .unwrap_or_default();
    let mut scanner_params = cfg.scanner.clone();
    scanner_params.scenario_file = cfg.scenario.display().to_string();
    let mut sim = Simulator::new(scanner_params.clone(), scenario)?;
    let model_dir = Path::new(&cfg.matching.model_directory);
    let library = fts_models::ModelLibrary::load_dir(model_dir)
        .map_err(|e| anyhow::anyhow!("loading the model library {}: {e}", model_dir.display()))?;
    let models = model_matching::prepare_library(&library, &cfg.matching.model_ids)?;
    let symmetry = symmetry_group(
        library
            .get(&true_model)
            .map(|m| m.symmetry.as_slice())
            .unwrap_or(&[]),
    );
    let matcher = Matcher::new(cfg.matching.clone(), models)?;
    let mut filter = PoseFilter::new(&cfg.filter)?;
    let mut segmenter = segmentation::Segmenter::new(cfg.segmentation.clone())?;
    // The platform attitude as the pose_kalman node gets it: /tf (odom -> base_link per frame) and the
    // static mount base_link -> scanner_optical_frame (/tf_static; one composed transform here).
    let mut platform = PlatformTransforms::new(
        &cfg.filter.platform_frame,
        &cfg.filter.reference_frame,
        cfg.filter.history_s + 2.0,
        cfg.filter.attitude_max_extrapolation_s,
    );
    let stabilise = !cfg.filter.platform_frame.is_empty();
    let frame_params = FrameParams::default();
    let period = 1.0 / scanner_params.frame_rate_hz;
    let mut out = PipelineResult {
        report: RunReport {
            scenario: scenario_name,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut tracked: Option<String> = None;
    for k in 0..cfg.frames {
        let t0 = Instant::now();
        let frame = sim.generate(k as f64 * period);
        let stamp = Time::from_secs_f64(frame.stamp_s);
        let msgs = frame_messages(&frame, stamp, &frame_params, false);
        if stabilise {
            if k == 0 {
                let _ = platform.add_static(
                    &frame_params.base_link,
                    &cfg.filter.reference_frame,
                    frame.base_link_from_optical,
                );
            }
            add_platform_tf(&mut platform, &msgs.tf);
        }
        let motion = platform.motion_at(frame.stamp_s).ok();
        let t_scan = Instant::now();
        out.latency.scan.push((t_scan - t0).as_secs_f64());

        let seg = segmentation::RangeFrame::from_messages(
            &msgs.range,
            &msgs.range_sigma,
            &msgs.reflectance,
            &msgs.scan_info,
        )
        .and_then(|rf| segmenter.segment(&rf));
        let t_seg = Instant::now();
        out.latency
            .segmentation
            .push((t_seg - t_scan).as_secs_f64());
        let seg = match seg {
            Ok(s) => Some(s),
            Err(_) => {
                out.segmentation_failures += 1;
                None
            }
        };
        if k == cfg.capture_frame
            && let Some(seg) = &seg
        {
            out.report.frame = Some(FrameImages {
                width: frame.raster.width,
                height: frame.raster.height,
                range_m: frame.range_m.clone(),
                reflectance: frame.reflectance.clone(),
                labels: seg.labels.clone(),
            });
        }
        let map = seg.as_ref().map(|s| s.to_feature_map());
        let t_map = Instant::now();
        let prediction = tracked.as_ref().and_then(|id| {
            let e = filter.estimate_in_reference(frame.stamp_s, motion.as_ref())?;
            (e.is_valid() && e.attitude_valid).then(|| Prediction {
                model_id: id.clone(),
                scanner_from_target: nalgebra::Isometry3::from_parts(
                    e.state.position_m.into(),
                    e.state.attitude,
                ),
                motion: Some(scan_motion(&e)),
            })
        });
        let range_frame = range_frame_from_msgs(&msgs.range, &msgs.scan_info).ok();
        let outcome = match (map.as_ref().map(scene_from_feature_map), &range_frame) {
            (Some(Ok((scene, _))), Some(rf)) => {
                Some(matcher.match_frame(&scene, Some(rf), prediction.as_ref()))
            }
            _ => None,
        };
        // No model match: the coarse centroid (position only) of a compact blob, as model_matching does.
        let coarse = match (&outcome, &range_frame) {
            (Some(o), _) if o.matched => None,
            (_, Some(rf)) => {
                let sigma: Option<Vec<f32>> = fts_msgs::image::pixels_of_size(
                    &msgs.range_sigma,
                    msgs.scan_info.width,
                    msgs.scan_info.height,
                )
                .ok();
                coarse_centroid(rf, sigma.as_deref(), &cfg.matching.coarse).ok()
            }
            _ => None,
        };
        let t_match = Instant::now();
        if let Some(c) = &coarse {
            out.coarse_measurements += 1;
            let pm = fts_msgs::geometry_msgs::PoseWithCovarianceStamped {
                header: msgs.range.header.clone(),
                pose: coarse_pose(c),
            };
            let dp = c.position_m - frame.truth.optical_from_target.translation.vector;
            if let Some(inv) = c.covariance_m2.try_inverse() {
                out.coarse_nees.push(dp.dot(&(inv * dp)));
            }
            out.coarse_errors.push(dp.norm());
            if filter
                .process(&measurement(
                    &pm,
                    &[],
                    motion.map(|m| m.odom_from_reference),
                ))
                .is_err()
            {
                out.rejected_measurements += 1;
            }
        }
        out.latency.matching.push((t_match - t_map).as_secs_f64());
        if let Some(outcome) = &outcome {
            let header = msgs.range.header.clone();
            let mm = model_match_msg(outcome, header.clone(), (t_match - t_map).as_secs_f64());
            if mm.matched {
                out.matched_frames += 1;
                if mm.model_id == true_model {
                    out.correct_identifications += 1;
                }
                tracked = Some(mm.model_id.clone());
            } else {
                tracked = None;
            }
            if let Some(pm) = pose_msg(outcome, header) {
                if let Some(iso) = pm.pose.pose.to_isometry() {
                    let truth = &frame.truth.optical_from_target;
                    let dp = iso.translation.vector - truth.translation.vector;
                    // Against the nearest pose equivalent under the target's symmetry.
                    let dth = symmetry
                        .iter()
                        .map(|s| (iso.rotation * (truth.rotation * s).inverse()).scaled_axis())
                        .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                        .unwrap_or_else(|| (iso.rotation * truth.rotation.inverse()).scaled_axis());
                    let e = nalgebra::Vector6::new(dp.x, dp.y, dp.z, dth.x, dth.y, dth.z);
                    let cov = nalgebra::Matrix6::from_row_slice(&pm.pose.covariance);
                    if let Some(inv) = cov.try_inverse() {
                        out.measurement_nees.push((e.transpose() * inv * e)[(0, 0)]);
                    }
                    out.measurement_error_axes
                        .push((e, cov.diagonal().map(|v| v.max(0.0).sqrt())));
                    out.measurement_errors.push((dp.norm(), dth.norm()));
                }
                if filter
                    .process(&measurement(
                        &pm,
                        &mm.equivalent_poses,
                        motion.map(|m| m.odom_from_reference),
                    ))
                    .is_err()
                {
                    out.rejected_measurements += 1;
                }
            }
        }
        let est = filter.estimate_in_reference(frame.stamp_s, motion.as_ref());
        let t_filter = Instant::now();
        out.latency.filter.push((t_filter - t_match).as_secs_f64());
        out.latency
            .end_to_end
            .push((t_filter - t_scan).as_secs_f64());
        let Some(e) = est else { continue };
        if !e.is_valid() {
            continue;
        }
        let ts = truth_state(&frame.truth);
        let es = estimate_state(&e);
        let (range, mut err) = errors_symmetric(&es, &ts, &symmetry);
        if !e.attitude_valid {
            // Attitude not measured yet (centroid measurements only): no attitude rows.
            for x in &mut err[6..] {
                *x = f64::NAN;
            }
        }
        let d = e.docking();
        let att_cov = e.pose_covariance();
        let att_sigma = |i: usize| {
            if e.attitude_valid {
                att_cov[i].max(0.0).sqrt()
            } else {
                f64::NAN
            }
        };
        let rate_sigma = d
            .attitude_rate_radps
            .iter()
            .map(|q| q.sigma * q.sigma)
            .sum::<f64>()
            .sqrt();
        out.report.estimates.push(EstimateRecord {
            t_s: frame.stamp_s,
            true_range_m: range,
            status: e.status.as_str().to_string(),
            errors: err,
            sigmas: [
                d.range_m.sigma,
                d.range_rate_mps.sigma,
                d.azimuth_rad.sigma,
                d.elevation_rad.sigma,
                d.azimuth_rate_radps.sigma,
                d.elevation_rate_radps.sigma,
                att_sigma(21),
                att_sigma(28),
                att_sigma(35),
                rate_sigma,
            ],
            estimate: crate::monitor::table_values(&es),
            truth: crate::monitor::table_values(&ts),
        });
    }
    out.frames = cfg.frames;
    let lines = out.latency_lines();
    out.report.notes.extend(lines);
    Ok(out)
}

/// The filter's estimate of the target's motion relative to the scanner during the scan, for the
/// matcher's de-skew (which adds the scanner's own turn from the frame's row corrections, as the
/// model_matching node does with pose_kalman's odometry twist), in scanner optical axes at the
/// stamp, origin at the scanner. The velocity is error-state block 3..6, the angular velocity
/// `R ω_rel` from the body-axes rate (block 9..12, rotated), with their covariance (the attitude
/// error's share in `R ω` is second order and left out).
fn scan_motion(e: &pose_kalman::Estimate) -> model_matching::deskew::TargetMotion {
    let r = e.state.attitude.to_rotation_matrix().into_inner();
    let mut g = nalgebra::SMatrix::<f64, 6, 12>::zeros();
    g.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&nalgebra::Matrix3::identity());
    g.fixed_view_mut::<3, 3>(3, 9).copy_from(&r);
    model_matching::deskew::TargetMotion {
        origin_m: e.state.position_m.into(),
        velocity_m_s: e.state.velocity_mps,
        angular_velocity_rad_s: r * e.relative_rate_radps(),
        covariance: g * e.covariance * g.transpose(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Long-range acquisition at 1 km: no model can match a ~2-pixel target, so the pipeline measures
    /// the coarse centroid; the filter tracks range and bearing from it, reports the attitude as
    /// unavailable (no attitude rows, NaN attitude sigmas) and its range is within Table 1's 1 %.
    #[test]
    fn long_range_gives_position_only_estimates() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut cfg = PipelineConfig::new(
            root.join("config/scenarios/long_range_acquisition.yaml"),
            30,
        );
        cfg.matching.model_directory = root.join("config/models").display().to_string();
        let r = run(&cfg).unwrap();
        assert_eq!(r.matched_frames, 0);
        assert!(r.coarse_measurements >= 15, "{}", r.coarse_measurements);
        let est = &r.report.estimates;
        assert!(!est.is_empty());
        for e in est {
            // Range within 1 % of ~1 km; attitude errors and sigmas not available.
            assert!(e.errors[0].abs() < 0.01 * e.true_range_m, "{e:?}");
            assert!(e.errors[6..].iter().all(|x| x.is_nan()), "{e:?}");
            assert!(e.sigmas[6..9].iter().all(|x| x.is_nan()), "{e:?}");
        }
        let (nees, _) = median_p99(&r.coarse_nees);
        assert!(nees < 3.0 * 2.37, "coarse NEES median {nees}");
    }
}
