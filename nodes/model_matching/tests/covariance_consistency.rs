//! Law: the reported pose covariance is consistent with the actual pose errors. For an honest
//! covariance the normalised estimation error squared `NEES = eᵀ P⁻¹ e` (e = (δt, δθ), δθ =
//! log(R_meas·R_true⁻¹) in the scanner frame, the `PoseWithCovariance` convention) is χ²(6), so the
//! mean over N independent frames is χ²(6N)/N with mean 6.
//!
//! The frames come from the scanner simulator (AMCW noise, scan-motion distortion of a moving target,
//! mesh facets) and the real segmentation library, the same chain as the end-to-end harness. The
//! matcher is given the target's motion as the tracker would (here the simulator's truth; pose_kalman's
//! estimate is within 0.01 m/s), so it de-skews the scan ([`model_matching::deskew`]).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::{MatchParams, Matcher, Prediction, prepare_library};
use nalgebra::Vector6;

/// NEES of the matched frames of a scenario, one frame every `dt` seconds.
fn scenario_nees(
    params: MatchParams,
    scenario: &str,
    frames: usize,
    dt: f64,
    deskew: bool,
) -> Vec<f64> {
    let m = Matcher::new(params, prepare_library(&common::library(), &[]).unwrap()).unwrap();
    let mut sim = common::simulator(scenario);
    let mut nees = Vec::new();
    for k in 0..frames {
        let (frame, range, scene) = common::segmented_frame(&mut sim, k as f64 * dt);
        let truth = &frame.truth;
        // Tracking with the true pose as the prediction: with `deskew` its motion is known (the scan is
        // de-skewed), otherwise not (the acquisition prior on the motion applies).
        let prediction = Prediction {
            model_id: truth.model_id.clone(),
            scanner_from_target: truth.optical_from_target,
            motion: deskew.then(|| common::truth_motion(truth)),
        };
        let out = m.match_frame(&scene, Some(&range), Some(&prediction));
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

/// The covariance before the de-skew: every scan-motion term off, the floors and correlation count
/// calibrated then (point fit counted as 2 correlated samples, 1 mm and 0.3 mrad floors).
fn before_deskew() -> MatchParams {
    MatchParams {
        point_fit_correlation_samples: 2.0,
        pose_position_floor_m: 0.001,
        pose_attitude_floor_rad: 0.0003,
        acquisition_max_relative_speed_m_s: 0.0,
        ..MatchParams::default()
    }
}

/// Median NEES within a factor 2 of the χ²(6) median 5.35, i.e. the 1-sigma scale is right within
/// √2. With 30 frames the sample median of an honest χ²(6) lies in [3.3, 8.0] with probability 0.99;
/// the extra margin is the calibration tolerance (one correlation count for every scenario). The
/// covariance before the de-skew (floors sized to hide part of the scan-motion tilt, 2 correlated
/// samples, no scan-motion term) is overconfident by a factor 17 in NEES on the fast glideslope.
const NEES_MEDIAN_BOUNDS: std::ops::RangeInclusive<f64> = (5.35 / 2.0)..=(5.35 * 2.0);

#[test]
fn pose_covariance_is_consistent_with_the_errors_on_a_tumbling_target() {
    let nees = scenario_nees(MatchParams::default(), "fast_tumble.yaml", 30, 0.7, true);
    assert!(nees.len() >= 25, "only {} frames matched", nees.len());
    let med = median(&nees);
    eprintln!("median NEES {med:.2}: {nees:.1?}");
    assert!(
        NEES_MEDIAN_BOUNDS.contains(&med),
        "median NEES {med:.2} outside {NEES_MEDIAN_BOUNDS:?}"
    );
    // The law can fail: see the glideslope test (the covariance before the de-skew is overconfident
    // there by a factor 17 in NEES).
}

#[test]
fn pose_covariance_is_consistent_on_docking_and_strut_retrieval() {
    for scenario in ["docking_approach.yaml", "strut_retrieval.yaml"] {
        let nees = scenario_nees(MatchParams::default(), scenario, 30, 0.7, true);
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
/// surface by `v_l / (R ω)` = 8.6 mrad about the optical x axis, an attitude error common to all
/// samples of a frame that the fit and the floors cannot see. De-skewed with the relative motion
/// known the law holds; without the de-skew and without a scan-motion term (the matcher before
/// the de-skew) the covariance is overconfident on that axis and the median NEES exceeds the upper
/// bound.
#[test]
fn pose_covariance_is_consistent_on_the_fast_glideslope_once_de_skewed() {
    let nees = scenario_nees(MatchParams::default(), "docking_demo.yaml", 30, 0.7, true);
    assert!(nees.len() >= 25, "only {} frames matched", nees.len());
    let med = median(&nees);
    eprintln!("docking_demo de-skewed: median NEES {med:.2}");
    assert!(
        NEES_MEDIAN_BOUNDS.contains(&med),
        "median NEES {med:.2} outside {NEES_MEDIAN_BOUNDS:?}"
    );
    let without = median(&scenario_nees(
        before_deskew(),
        "docking_demo.yaml",
        30,
        0.7,
        false,
    ));
    eprintln!("docking_demo before the de-skew: median NEES {without:.2}");
    assert!(
        without > *NEES_MEDIAN_BOUNDS.end(),
        "without the de-skew the median NEES {without:.2} should exceed the bound"
    );
}
