//! Start-up of a tumbling target whose first frames are biased beyond their covariance (fast_tumble: the
//! matcher's first second of frames is off by 0.1–0.3 deg along the spin axis while claiming 0.03 deg).
#![allow(clippy::unwrap_used)]

mod common;

use common::{Truth, chi2_quantile, diagonal_pose_covariance, error12, gauss3};
use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{Params, Pose, PoseFilter, PoseMeasurement, Status, so3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// White attitude noise per axis, as claimed [rad] (0.03 deg).
const ROT_SIGMA_RAD: f64 = 5.2e-4;
/// White position noise per axis [m].
const POS_SIGMA_M: f64 = 1e-3;
/// Bias of the start-up frames along the spin axis [rad] (0.25 deg).
const BIAS_RAD: f64 = 4.4e-3;
/// The biased frames: 0.1 s to 1.0 s.
const BIASED_UNTIL_S: f64 = 1.0;
/// Frame period [s].
const DT_S: f64 = 0.1;

/// Runs 12 s of a 6 deg/s tumble about an oblique axis; returns, for each 10 Hz sample at which the filter
/// reports `tracking`, (time [s], rate error norm [rad/s], rate NEES (3 dof)), and the time of the first.
fn run(seed: u64, params: &Params) -> (Vec<(f64, f64, f64)>, Option<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = PoseFilter::new(params).unwrap();
    let w = Vector3::new(1.0, 0.5, -0.8).normalize() * 6f64.to_radians();
    let q0 = UnitQuaternion::from_euler_angles(0.4, -0.3, 1.2);
    let p = Vector3::new(0.5, -0.2, 30.0);
    let cov = diagonal_pose_covariance(POS_SIGMA_M, ROT_SIGMA_RAD);
    let mut out = Vec::new();
    let mut first = None;
    for k in 0..120 {
        let t = DT_S * k as f64;
        let truth_q = q0 * so3::exp(&(w * t));
        // Spin axis in reference axes: the attitude error a scan-timing bias makes.
        let axis = (truth_q * w).normalize();
        let bias = if k >= 1 && t <= BIASED_UNTIL_S + 1e-9 {
            axis * BIAS_RAD
        } else {
            Vector3::zeros()
        };
        let q = so3::exp(&(bias + gauss3(&mut rng) * ROT_SIGMA_RAD)) * truth_q;
        // A gated frame (the step where the bias ends) is part of the behaviour under test.
        let _ = f.process(&PoseMeasurement {
            stamp_s: t,
            pose: Pose::new(p + gauss3(&mut rng) * POS_SIGMA_M, q),
            covariance: cov,
            equivalent_poses: vec![],
            odom_from_reference: None,
        });
        let e = f.estimate(t).unwrap();
        if e.status == Status::Tracking {
            first.get_or_insert(t);
            let truth = Truth {
                p,
                v: Vector3::zeros(),
                q: truth_q,
                w,
            };
            let dw = error12(&e, &truth).fixed_rows::<3>(9).into_owned();
            let c = e.covariance.fixed_view::<3, 3>(9, 9).into_owned();
            let nees = dw.dot(&(c.try_inverse().unwrap() * dw));
            out.push((t, dw.norm(), nees));
        }
    }
    (out, first)
}

/// Law (`converged_consistent_measurements`, default 30 = 3 s): the track is reported converged once the
/// rate has had 3 s of consistent frames, and from then on the published rate 1σ covers the error.
/// * X: converged within 1 s (the biased frames) + 3 s (the consistent run) + 1 s.
/// * At every converged sample the rate NEES (3 dof) is within χ²₃(0.999) = 16.3: the start-up bias is
///   not hidden behind a small σ.
/// * Y: 3 s after convergence (3 s more of frames under the nominal angular noise) the error norm is
///   within √χ²₃(0.999) = 4.0 times the per-axis 1σ of a line through N = 30 frames of σa = 0.03 deg
///   over T = 3 s, √12 σa / (√N T) = 0.0063 deg/s: 0.025 deg/s.
/// * The former default (10, 1 s) reports convergence with the biased frames still in the rate: its
///   worst converged error is larger than with 30.
#[test]
fn rate_is_known_when_the_track_is_reported_converged() {
    let sigma_a = ROT_SIGMA_RAD;
    let n: f64 = 30.0;
    let t = 3.0;
    let per_axis = 12f64.sqrt() * sigma_a / (n.sqrt() * t);
    let chi2 = chi2_quantile(3.0, 3.09);
    let bound = chi2.sqrt() * per_axis;
    let params = Params {
        // No scan-timing error is simulated (the bias is a fixed offset), so no timing term.
        measurement_time_sigma_s: 0.0,
        ..Params::default()
    };
    assert_eq!(params.converged_consistent_measurements, 30);
    let (mut worst_new, mut worst_old) = (0.0f64, 0.0f64);
    for seed in 0..10 {
        let (samples, first) = run(seed, &params);
        let first = first.expect("never converged");
        assert!(
            first <= BIASED_UNTIL_S + 3.0 + 1.0 + 1e-9,
            "seed {seed}: converged only at {first:.1} s"
        );
        for (ts, e, nees) in &samples {
            assert!(
                *nees <= chi2,
                "seed {seed}, t = {ts:.1} s: rate NEES {nees:.1} beyond {chi2:.1}"
            );
            if *ts >= first + t {
                assert!(
                    *e <= bound,
                    "seed {seed}, t = {ts:.1} s: rate error {:.4} deg/s beyond {:.4} deg/s",
                    e.to_degrees(),
                    bound.to_degrees()
                );
            }
            worst_new = worst_new.max(*e);
        }
        let old = Params {
            converged_consistent_measurements: 10,
            ..params.clone()
        };
        let (samples, _) = run(seed, &old);
        worst_old = samples.iter().fold(worst_old, |m, s| m.max(s.1));
    }
    assert!(
        worst_old > 1.5 * worst_new,
        "worst converged rate error: 1 s run {:.4} deg/s, 3 s run {:.4} deg/s",
        worst_old.to_degrees(),
        worst_new.to_degrees()
    );
}

/// Runs `duration_s` of a clean 6 deg/s tumble at 10 Hz in which the frames `outlier(k)` are 180 deg
/// flipped about the target's body x axis (a mis-matched frame, gated by the filter); returns the time of
/// the first `tracking` estimate.
fn converged_at(seed: u64, duration_s: f64, outlier: impl Fn(usize) -> bool) -> Option<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    let w = Vector3::new(1.0, 0.5, -0.8).normalize() * 6f64.to_radians();
    let q0 = UnitQuaternion::from_euler_angles(0.4, -0.3, 1.2);
    let p = Vector3::new(0.5, -0.2, 20.0);
    let cov = diagonal_pose_covariance(POS_SIGMA_M, ROT_SIGMA_RAD);
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    for k in 0..(duration_s / DT_S).round() as usize {
        let t = DT_S * k as f64;
        let mut truth_q = q0 * so3::exp(&(w * t));
        if k > 0 && outlier(k) {
            truth_q *= flip;
        }
        let q = so3::exp(&(gauss3(&mut rng) * ROT_SIGMA_RAD)) * truth_q;
        let _ = f.process(&PoseMeasurement {
            stamp_s: t,
            pose: Pose::new(p + gauss3(&mut rng) * POS_SIGMA_M, q),
            covariance: cov,
            equivalent_poses: vec![],
            odom_from_reference: None,
        });
        if f.estimate(t).is_some_and(|e| e.status == Status::Tracking) {
            return Some(t);
        }
    }
    None
}

/// Law (consistency run and outliers): a lone gated outlier (cooperative_targets: ~1 frame in 6 flipped
/// by the retro-reflector glints) does not restart the run of `converged_consistent_measurements` (30)
/// consistent frames, so with every 6th frame an outlier the track converges after 30 accepted frames,
/// i.e. within 30 · 6/5 + 10 (start-up) frames = 4.6 s; two outliers in a row do restart it, so with
/// pairs of outliers every 6 frames (runs of 4) it never converges. Restarting on every gated frame
/// (the former rule) never converged in the first case either.
#[test]
fn lone_gated_outliers_do_not_hold_back_convergence_but_repeated_ones_do() {
    for seed in 0..4 {
        let t = converged_at(seed, 10.0, |k| k % 6 == 0);
        assert!(
            t.is_some_and(|t| t <= 4.6),
            "seed {seed}: lone outliers, converged at {t:?}"
        );
        let t = converged_at(seed, 10.0, |k| k % 6 == 0 || k % 6 == 1);
        assert!(
            t.is_none(),
            "seed {seed}: paired outliers, converged at {t:?}"
        );
        // Without outliers: 30 frames plus the start-up.
        let t = converged_at(seed, 10.0, |_| false);
        assert!(
            t.is_some_and(|t| (2.9..=4.0).contains(&t)),
            "seed {seed}: clean, converged at {t:?}"
        );
    }
}
