//! Law: the reported pose covariance is consistent with the actual pose errors. For an honest
//! covariance the normalised estimation error squared `NEES = eᵀ P⁻¹ e` (e = (δt, δθ), δθ =
//! log(R_meas·R_true⁻¹) in the scanner frame, the `PoseWithCovariance` convention) is χ²(6), so the
//! mean over N independent frames is χ²(6N)/N with mean 6.
//!
//! The frames come from the scanner simulator (AMCW noise, scan-motion distortion of a tumbling target,
//! mesh facets) and the real segmentation library, the same chain as the end-to-end harness: their
//! errors are correlated across pixels, so a covariance that counts every range point as independent is
//! overconfident by one to two orders of magnitude in NEES and fails the upper bound.
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::matcher::ScanMotion;
use model_matching::{MatchParams, Matcher, prepare_library};
use nalgebra::Vector6;

/// NEES of the matched frames of a scenario, one frame every `dt` seconds.
fn scenario_nees(
    params: MatchParams,
    scenario: &str,
    frames: usize,
    dt: f64,
    motion: bool,
) -> Vec<f64> {
    let m = Matcher::new(params, prepare_library(&common::library(), &[]).unwrap()).unwrap();
    let path = format!(
        "{}/../../config/scenarios/{scenario}",
        env!("CARGO_MANIFEST_DIR")
    );
    let scenario = scanner_driver::scenario::Scenario::load(&path).unwrap();
    let sp = scanner_driver::ScannerParams::default();
    let elevation_scan_rate_rad_s = sp.fov_elevation_rad * sp.frame_rate_hz / sp.scan_duty;
    let mut sim = scanner_driver::Simulator::new(sp, scenario).unwrap();
    let fp = scanner_driver::params::FrameParams::default();
    let seg = segmentation::SegmentationParams::default();
    let mut nees = Vec::new();
    for k in 0..frames {
        let t = k as f64 * dt;
        let frame = sim.generate(t);
        let stamp = fts_msgs::builtin_interfaces::Time {
            sec: t.floor() as i32,
            nanosec: ((t - t.floor()) * 1e9) as u32,
        };
        let msg = scanner_driver::messages::frame_messages(&frame, stamp, &fp, false);
        let seg_frame = segmentation::RangeFrame::from_messages(
            &msg.range,
            &msg.range_sigma,
            &msg.reflectance,
            &msg.scan_info,
        )
        .unwrap();
        let map = segmentation::segment(&seg_frame, &seg)
            .map(|s| s.to_feature_map())
            .unwrap_or_default();
        let (scene, _) = model_matching::convert::scene_from_feature_map(&map).unwrap();
        let range =
            model_matching::convert::range_frame_from_msgs(&msg.range, &msg.scan_info).unwrap();
        let truth = &frame.truth;
        let scan_motion = ScanMotion {
            velocity_m_s: truth.optical_from_target.rotation * truth.linear_velocity_m_s,
            elevation_scan_rate_rad_s,
        };
        let out =
            m.match_frame_in_motion(&scene, Some(&range), None, motion.then_some(&scan_motion));
        let Some(b) = out
            .best
            .filter(|b| out.matched && b.model_id == truth.model_id)
        else {
            continue;
        };
        // The symmetric copy nearest the truth (the covariance is the same for every copy: left
        // perturbations in the scanner frame).
        let t_true = &truth.optical_from_target;
        let est = b
            .equivalent_poses
            .iter()
            .min_by(|x, y| {
                x.rotation
                    .angle_to(&t_true.rotation)
                    .total_cmp(&y.rotation.angle_to(&t_true.rotation))
            })
            .unwrap();
        let dt = est.translation.vector - t_true.translation.vector;
        let dr = (est.rotation * t_true.rotation.inverse()).scaled_axis();
        let e = Vector6::new(dt.x, dt.y, dt.z, dr.x, dr.y, dr.z);
        let inv = b.covariance.try_inverse().unwrap();
        let n = (e.transpose() * inv * e)[(0, 0)];
        nees.push(n);
    }
    nees
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// The covariance of the colleague's first version: every range point independent, no model floor.
fn point_fit_only() -> MatchParams {
    MatchParams {
        point_fit_correlation_samples: 1.0,
        pose_position_floor_m: 0.0,
        pose_position_floor_fraction: 0.0,
        pose_attitude_floor_rad: 0.0,
        ..MatchParams::default()
    }
}

/// Median NEES within a factor 3 of the χ²(6) median 5.35, i.e. the 1-sigma scale is right within
/// √3. The factor is the calibration tolerance: the floors are fitted on three scenarios, and with
/// 30 frames the sample median of an honest χ²(6) lies in [3.3, 8.0] with probability 0.99, so an
/// honest covariance passes with margin while one overconfident by 2× in sigma (NEES ×4) does not.
const NEES_MEDIAN_BOUNDS: std::ops::RangeInclusive<f64> = (5.35 / 3.0)..=(5.35 * 3.0);

#[test]
fn pose_covariance_is_consistent_with_the_errors_on_a_tumbling_target() {
    let nees = scenario_nees(MatchParams::default(), "fast_tumble.yaml", 30, 0.7, false);
    assert!(nees.len() >= 25, "only {} frames matched", nees.len());
    let med = median(&nees);
    eprintln!("median NEES {med:.2}: {nees:.1?}");
    assert!(
        NEES_MEDIAN_BOUNDS.contains(&med),
        "median NEES {med:.2} outside {NEES_MEDIAN_BOUNDS:?}"
    );
    // The law can fail: the point-fit-only covariance is overconfident by more than an order of
    // magnitude in NEES on the same frames.
    let old = median(&scenario_nees(
        point_fit_only(),
        "fast_tumble.yaml",
        30,
        0.7,
        false,
    ));
    assert!(
        !NEES_MEDIAN_BOUNDS.contains(&old),
        "point-fit-only median NEES {old:.2}"
    );
}

#[test]
fn pose_covariance_is_consistent_on_docking_and_strut_retrieval() {
    for scenario in ["docking_approach.yaml", "strut_retrieval.yaml"] {
        let nees = scenario_nees(MatchParams::default(), scenario, 30, 0.7, false);
        assert!(
            nees.len() >= 25,
            "{scenario}: only {} frames matched",
            nees.len()
        );
        let med = median(&nees);
        eprintln!("{scenario}: median NEES {med:.2}");
        assert!(
            NEES_MEDIAN_BOUNDS.contains(&med),
            "{scenario}: median NEES {med:.2} outside {NEES_MEDIAN_BOUNDS:?}"
        );
    }
}

/// docking_demo closes on a 30 s glideslope (|Ṙ|/R = 1/30 s⁻¹): the row-by-row scan tilts every
/// surface by `v_l / (R ω)` = 8.5 mrad about the optical x axis (`scan_motion_covariance`), an
/// attitude error common to all samples of a frame that the fit and the floors cannot see. With the
/// relative velocity known (here the simulator's truth, as the tracker's estimate would give it:
/// range rate within 0.01 m/s) the covariance includes it and the law holds; without it the
/// covariance is overconfident on that axis and the median NEES exceeds the upper bound.
#[test]
fn pose_covariance_is_consistent_on_the_fast_glideslope_with_the_scan_motion_known() {
    let nees = scenario_nees(MatchParams::default(), "docking_demo.yaml", 30, 0.7, true);
    assert!(nees.len() >= 25, "only {} frames matched", nees.len());
    let med = median(&nees);
    eprintln!("docking_demo with scan motion: median NEES {med:.2}");
    assert!(
        NEES_MEDIAN_BOUNDS.contains(&med),
        "median NEES {med:.2} outside {NEES_MEDIAN_BOUNDS:?}"
    );
    let without = median(&scenario_nees(
        MatchParams::default(),
        "docking_demo.yaml",
        30,
        0.7,
        false,
    ));
    eprintln!("docking_demo without scan motion: median NEES {without:.2}");
    assert!(
        without > *NEES_MEDIAN_BOUNDS.end(),
        "without the scan-motion term the median NEES {without:.2} should exceed the bound"
    );
}
