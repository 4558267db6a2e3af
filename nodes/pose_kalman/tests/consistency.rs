//! Filter consistency: Monte-Carlo NEES within the chi-square 95% bounds, linearised 1σ of the Table 1
//! outputs against sampling, and covariance symmetric positive definite under property tests.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Noise, Truth, chi2_quantile, error12, gauss3, propagate_truth};
use nalgebra::{SMatrix, UnitQuaternion, Vector3};
use pose_kalman::{Params, Pose, PoseFilter, PoseMeasurement, ProcessModel, so3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const RUNS: usize = 40;
const STEPS: usize = 150;
const DT: f64 = 0.1;

/// Truth propagation for the Clohessy–Wiltshire case: Euler–Maruyama on the Hill equations (LVLH) plus
/// white acceleration, attitude `q ← Exp(-Ω h) q Exp(w h)` with the reference frame turning at `Ω`.
fn propagate_cw_truth<R: Rng>(
    rng: &mut R,
    x: &mut Truth,
    dt: f64,
    n: f64,
    lvlh_from_ref: &nalgebra::Matrix3<f64>,
    params: &Params,
    substeps: usize,
) {
    let h = dt / substeps as f64;
    let omega_ref = lvlh_from_ref.transpose() * Vector3::new(0.0, 0.0, n);
    for _ in 0..substeps {
        // RK2 (midpoint) on the deterministic part, noise added per substep.
        let acc = |p: &Vector3<f64>, v: &Vector3<f64>| {
            let pl = lvlh_from_ref * p;
            let vl = lvlh_from_ref * v;
            lvlh_from_ref.transpose()
                * Vector3::new(
                    3.0 * n * n * pl.x + 2.0 * n * vl.y,
                    -2.0 * n * vl.x,
                    -n * n * pl.z,
                )
        };
        let a1 = acc(&x.p, &x.v);
        let pm = x.p + x.v * (h / 2.0);
        let vm = x.v + a1 * (h / 2.0);
        let a2 = acc(&pm, &vm);
        let dv = gauss3(rng) * (params.linear_accel_noise_mps2_per_sqrt_hz * h.sqrt());
        x.p += vm * h + 0.5 * dv * h;
        x.v += a2 * h + dv;
        let dw = gauss3(rng) * (params.angular_accel_noise_radps2_per_sqrt_hz * h.sqrt());
        x.q = so3::exp(&(-omega_ref * h)) * x.q * so3::exp(&((x.w + 0.5 * dw) * h));
        x.w += dw;
    }
}

/// Truth drawn from the filter's own prior and process model; average NEES over the runs at every step
/// must lie in the two-sided 95% chi-square interval for 12·RUNS degrees of freedom at ≥ 90% of the steps
/// (95% expected; the steps are correlated), and the grand mean within ±0.6 of 12 (≈ 4 standard errors
/// of the correlated mean). Run for constant velocity and for Clohessy–Wiltshire (at a fast mean motion,
/// 0.01 rad/s, so that 15 s spans 0.15 rad of orbit, with a non-trivial LVLH-from-reference rotation).
#[test]
fn monte_carlo_nees_within_chi_square_bounds() {
    for model in [
        ProcessModel::ConstantVelocity,
        ProcessModel::ClohessyWiltshire,
    ] {
        let (mean, inside, lo, hi, gated) = nees_case(model, model);
        assert!(
            gated <= RUNS * STEPS / 200,
            "{gated} genuine measurements gated"
        );
        assert!(
            inside as f64 >= 0.9 * STEPS as f64,
            "only {inside}/{STEPS} steps inside [{lo}, {hi}]"
        );
        assert!((mean - 12.0).abs() < 0.6, "mean NEES {mean}");
    }
    // The test can fail: a constant-velocity filter on Clohessy–Wiltshire truth is inconsistent.
    let (mean, _, _, hi, _) = nees_case(
        ProcessModel::ClohessyWiltshire,
        ProcessModel::ConstantVelocity,
    );
    assert!(mean > hi, "model mismatch not detected: mean NEES {mean}");
}

/// Mean NEES, steps inside the band, the band, and the gated count.
fn nees_case(model: ProcessModel, filter_model: ProcessModel) -> (f64, usize, f64, f64, usize) {
    let params = Params {
        process_model: model,
        mean_motion_radps: 0.01,
        lvlh_from_reference_rpy_rad: [0.4, -0.3, 1.2],
        linear_accel_noise_mps2_per_sqrt_hz: 0.01,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: 0.01,
        initial_angular_accel_noise_radps2_per_sqrt_hz: 0.005,
        angular_accel_noise_radps2_per_sqrt_hz: 0.005,
        initial_velocity_sigma_mps: 0.1,
        initial_angular_rate_sigma_radps: 0.05,
        // The simulated measurements have no scan-timing error: no timing term.
        measurement_time_sigma_s: 0.0,
        ..Params::default()
    };
    let [r, p, y] = params.lvlh_from_reference_rpy_rad;
    let lvlh_from_ref = *UnitQuaternion::from_euler_angles(r, p, y)
        .to_rotation_matrix()
        .matrix();
    let omega_ref = match model {
        ProcessModel::ConstantVelocity => Vector3::zeros(),
        ProcessModel::ClohessyWiltshire => lvlh_from_ref.transpose() * Vector3::new(0.0, 0.0, 0.01),
    };
    let noise = Noise::matcher();
    let mut nees = vec![0.0; STEPS];
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut gated = 0usize;
    for _ in 0..RUNS {
        let mut f = PoseFilter::new(&Params {
            process_model: filter_model,
            ..params.clone()
        })
        .unwrap();
        let q = so3::exp(&(gauss3(&mut rng) * 2.0));
        let mut x = Truth {
            p: Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(10.0..30.0),
            ),
            v: gauss3(&mut rng) * params.initial_velocity_sigma_mps,
            q,
            // The filter's prior: relative rate zero ± sigma, i.e. inertial rate R^T Ω + noise.
            w: q.inverse() * omega_ref + gauss3(&mut rng) * params.initial_angular_rate_sigma_radps,
        };
        for (k, slot) in nees.iter_mut().enumerate() {
            if k > 0 {
                match model {
                    ProcessModel::ConstantVelocity => propagate_truth(
                        &mut rng,
                        &mut x,
                        DT,
                        params.linear_accel_noise_mps2_per_sqrt_hz,
                        params.angular_accel_noise_radps2_per_sqrt_hz,
                        20,
                    ),
                    ProcessModel::ClohessyWiltshire => {
                        propagate_cw_truth(&mut rng, &mut x, DT, 0.01, &lvlh_from_ref, &params, 20)
                    }
                }
            }
            let t = k as f64 * DT;
            // The 0.999 gate rejects ~0.1% of genuine measurements.
            if f.process(&noise.measure(&mut rng, t, &x.p, &x.q)).is_err() {
                gated += 1;
            }
            let e = f.estimate(t).unwrap();
            let err = error12(&e, &x);
            let chol = e.covariance.cholesky().unwrap();
            *slot += err.dot(&chol.solve(&err)) / RUNS as f64;
        }
    }
    let dof = 12.0 * RUNS as f64;
    let lo = chi2_quantile(dof, -1.959_964) / RUNS as f64;
    let hi = chi2_quantile(dof, 1.959_964) / RUNS as f64;
    let inside = nees.iter().filter(|n| (lo..=hi).contains(*n)).count();
    let mean = nees.iter().sum::<f64>() / STEPS as f64;
    eprintln!(
        "truth {model:?}, filter {filter_model:?}: NEES mean {mean:.3} (12 expected), 95% band per step [{lo:.2}, {hi:.2}], inside {inside}/{STEPS}, gated {gated}"
    );
    (mean, inside, lo, hi, gated)
}

/// The linearised 1σ of every Table 1 quantity equals the spread of that quantity over states sampled
/// from the estimate's covariance (to the sampling error, 3% for 4000 samples, plus 2% linearisation).
#[test]
fn table1_sigmas_match_sampling() {
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let params = Params::default();
    let mut f = PoseFilter::new(&params).unwrap();
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.5, 2.0);
    let noise = Noise::matcher();
    for k in 0..30 {
        let t = k as f64 * 0.1;
        let p = Vector3::new(2.0 + 0.05 * t, -1.0, 15.0 - 0.1 * t);
        let q = q0 * so3::exp(&(Vector3::new(0.01, 0.02, -0.03) * t));
        f.process(&noise.measure(&mut rng, t, &p, &q)).unwrap();
    }
    let e = f.estimate(3.2).unwrap();
    let d = e.docking();
    let sig = [
        d.range_m.sigma,
        d.range_rate_mps.sigma,
        d.azimuth_rad.sigma,
        d.elevation_rad.sigma,
        d.azimuth_rate_radps.sigma,
        d.elevation_rate_radps.sigma,
        d.roll_rad.sigma,
        d.pitch_rad.sigma,
        d.yaw_rad.sigma,
        d.attitude_rate_radps[0].sigma,
        d.attitude_rate_radps[1].sigma,
        d.attitude_rate_radps[2].sigma,
    ];
    let l = e.covariance.cholesky().unwrap().l();
    let n = 4000;
    let mut acc = [0.0f64; 12];
    let base = pose_kalman::table1_values(
        &e.state.position_m,
        &e.state.velocity_mps,
        &e.state.attitude,
        &e.relative_rate_radps(),
        &e.body_from_reference,
    );
    for _ in 0..n {
        let z = SMatrix::<f64, 12, 1>::from_fn(|_, _| rng.sample(rand_distr::StandardNormal));
        let dx = l * z;
        let mut s = e.state.clone();
        s.position_m += dx.fixed_rows::<3>(0);
        s.velocity_mps += dx.fixed_rows::<3>(3);
        s.attitude = so3::exp(&dx.fixed_rows::<3>(6).into_owned()) * s.attitude;
        s.inertial_rate_radps += dx.fixed_rows::<3>(9);
        let rel = s.inertial_rate_radps - s.attitude.inverse() * e.reference_rate_radps;
        let y = pose_kalman::table1_values(
            &s.position_m,
            &s.velocity_mps,
            &s.attitude,
            &rel,
            &e.body_from_reference,
        );
        for i in 0..12 {
            acc[i] += so3::wrap_angle(y[i] - base[i]).powi(2);
        }
    }
    for i in 0..12 {
        let sampled = (acc[i] / n as f64).sqrt();
        let rel = (sampled - sig[i]).abs() / sig[i];
        assert!(
            rel < 0.06,
            "output {i}: linearised {} vs sampled {sampled}",
            sig[i]
        );
    }
}

fn spd_check(f: &PoseFilter, t: f64) -> Result<(), TestCaseError> {
    if let Some(e) = f.estimate(t) {
        let p = e.covariance;
        let asym = (p - p.transpose()).abs().max();
        prop_assert!(asym <= 1e-12 * p.abs().max(), "asymmetry {asym}");
        let eig = p.symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() > 0.0, "min eigenvalue {}", eig.min());
        prop_assert!(p.cholesky().is_some());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Whatever the sequence — random poses over all attitudes, correlated or degenerate covariances,
    /// outliers, gaps, late and duplicate stamps, either process model — the covariance stays symmetric
    /// positive definite.
    #[test]
    fn covariance_stays_symmetric_positive_definite(
        seed in any::<u64>(),
        cw in any::<bool>(),
        steps in 5usize..60,
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = Params {
            process_model: if cw { ProcessModel::ClohessyWiltshire } else { ProcessModel::ConstantVelocity },
            lvlh_from_reference_rpy_rad: [0.4, -0.3, 1.2],
            ..Params::default()
        };
        let mut f = PoseFilter::new(&params).unwrap();
        let mut t = 0.0;
        let p0 = Vector3::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), rng.random_range(1.0..100.0));
        let q0 = so3::exp(&(gauss3(&mut rng) * 3.0));
        for _ in 0..steps {
            t += match rng.random_range(0..10) {
                0 => 0.0,
                1 => -rng.random_range(0.0..1.5),
                2 => rng.random_range(1.0..8.0),
                _ => rng.random_range(0.01..0.3),
            };
            // Random SPD-ish covariance: A Aᵀ scaled, sometimes with bad diagonals.
            let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let scale = 10f64.powf(rng.random_range(-8.0..-1.0));
            let mut c = a * a.transpose() * scale;
            if rng.random_range(0..8) == 0 { c[(2, 2)] = 0.0; }
            if rng.random_range(0..8) == 0 { c[(4, 4)] = -1e-3; }
            let mut cov = [0.0; 36];
            for i in 0..6 { for j in 0..6 { cov[6 * i + j] = c[(i, j)]; } }
            let outlier = rng.random_range(0..6) == 0;
            let p = p0 + gauss3(&mut rng) * if outlier { 5.0 } else { 0.01 };
            let q = so3::exp(&(gauss3(&mut rng) * if outlier { 1.0 } else { 0.003 })) * q0;
            let m = PoseMeasurement { stamp_s: t, pose: Pose::new(p, q), covariance: cov, equivalent_poses: vec![], odom_from_reference: None };
            let _ = f.process(&m);
            spd_check(&f, t)?;
            spd_check(&f, t + rng.random_range(0.0..20.0))?;
        }
    }
}
