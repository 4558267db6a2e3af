//! Measurement-time uncertainty (`measurement_time_sigma_s`): a tumbling target's pose is measured at an
//! instant spread over the frame's scan, not at its stamp.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Truth, chi2_quantile, diagonal_pose_covariance, error12, gauss3};
use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{Params, Pose, PoseFilter, PoseMeasurement, so3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Half the scan duration [s] (the 10 Hz scanner's 0.09 s raster).
const HALF_SCAN_S: f64 = 0.045;
/// White attitude noise of a measurement, per axis [rad] (0.03 deg, what the matcher claims).
const ROT_SIGMA_RAD: f64 = 5.2e-4;
/// White position noise per axis [m].
const POS_SIGMA_M: f64 = 1e-3;

/// Runs one 5 s track of a target tumbling at 6 deg/s about an oblique body axis, measured at 10 Hz at an
/// instant uniform within ±[`HALF_SCAN_S`] of each stamp, with a covariance that states only the white
/// noise; returns the attitude-rate NEES (3 dof) at the end.
fn rate_nees(seed: u64, time_sigma_s: f64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let params = Params {
        measurement_time_sigma_s: time_sigma_s,
        // A torque-free spherical target: no process noise to speak of, and no adaptive scale (the law is
        // about the measurement model alone).
        angular_accel_noise_radps2_per_sqrt_hz: 1e-7,
        initial_angular_accel_noise_radps2_per_sqrt_hz: 1e-7,
        adaptive_measurement_noise: false,
        mahalanobis_gate_chi2: 1e9,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    let w = Vector3::new(1.0, 0.5, -0.8).normalize() * 6f64.to_radians();
    let q0 = UnitQuaternion::from_euler_angles(0.4, -0.3, 1.2);
    let p = Vector3::new(0.5, -0.2, 30.0);
    let cov = diagonal_pose_covariance(POS_SIGMA_M, ROT_SIGMA_RAD);
    let mut t = 0.0;
    for k in 0..=50 {
        t = 0.1 * k as f64;
        let dt: f64 = rng.random_range(-HALF_SCAN_S..HALF_SCAN_S);
        let q = so3::exp(&(gauss3(&mut rng) * ROT_SIGMA_RAD)) * q0 * so3::exp(&(w * (t + dt)));
        let m = PoseMeasurement {
            stamp_s: t,
            pose: Pose::new(p + gauss3(&mut rng) * POS_SIGMA_M, q),
            covariance: cov,
            equivalent_poses: vec![],
            odom_from_reference: None,
        };
        f.process(&m).unwrap();
    }
    let e = f.estimate(t).unwrap();
    let truth = Truth {
        p,
        v: Vector3::zeros(),
        q: q0 * so3::exp(&(w * t)),
        w,
    };
    let err = error12(&e, &truth);
    let dw = err.fixed_rows::<3>(9).into_owned();
    let c = e.covariance.fixed_view::<3, 3>(9, 9).into_owned();
    dw.dot(&(c.try_inverse().unwrap() * dw))
}

/// Law: a time uniform over ±h has variance h²/3, so with `measurement_time_sigma_s = h/√3` the filter's
/// rate covariance is honest: over 40 independent tracks the summed rate NEES is χ² with 120 dof
/// (first-order exact: the added covariance uses the estimated rather than the true rate, whose error is
/// < 1 %), inside its 0.1 %–99.9 % quantiles. Without the term the 0.16 deg 1σ along the spin axis that the
/// scan adds is claimed as 0.03 deg and the sum is far above the 99.9 % quantile.
#[test]
fn rate_covariance_is_honest_with_the_scan_time_term_and_not_without() {
    let n = 40;
    let dof = 3.0 * n as f64;
    let (lo, hi) = (chi2_quantile(dof, -3.09), chi2_quantile(dof, 3.09));
    let honest: f64 = (0..n)
        .map(|s| rate_nees(s, HALF_SCAN_S / 3f64.sqrt()))
        .sum();
    assert!(
        (lo..=hi).contains(&honest),
        "rate NEES sum {honest:.1} outside [{lo:.1}, {hi:.1}]"
    );
    let naive: f64 = (0..n).map(|s| rate_nees(s, 0.0)).sum();
    assert!(
        naive > hi,
        "without the time term the rate NEES sum {naive:.1} should exceed {hi:.1}"
    );
}
