//! The Clohessy–Wiltshire model against an independent two-body integration: chaser and target orbits
//! integrated in ECI by RK4, converted to the chaser's LVLH frame and then to the scanner reference frame;
//! over one orbit the CW filter tracks the relative motion better than the constant-velocity filter.
#![allow(clippy::unwrap_used)]

mod common;

use common::Noise;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use pose_kalman::{Params, PoseFilter, ProcessModel, so3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const MU: f64 = 3.986_004_418e14;
const R0: f64 = 6_778_137.0;

type State6 = (Vector3<f64>, Vector3<f64>);

fn accel(r: &Vector3<f64>) -> Vector3<f64> {
    -MU * r / r.norm().powi(3)
}

fn rk4(s: &State6, h: f64) -> State6 {
    let f = |(r, v): &State6| (*v, accel(r));
    let add = |(r, v): &State6, (dr, dv): &State6, k: f64| (r + dr * k, v + dv * k);
    let k1 = f(s);
    let k2 = f(&add(s, &k1, h / 2.0));
    let k3 = f(&add(s, &k2, h / 2.0));
    let k4 = f(&add(s, &k3, h));
    (
        s.0 + (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0) * (h / 6.0),
        s.1 + (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1) * (h / 6.0),
    )
}

/// Rotation LVLH-from-ECI of the chaser (x radial, y along-track, z orbit normal) and the LVLH angular
/// velocity (LVLH axes).
fn lvlh(c: &State6) -> (Matrix3<f64>, Vector3<f64>) {
    let x = c.0.normalize();
    let h = c.0.cross(&c.1);
    let z = h.normalize();
    let y = z.cross(&x);
    let m = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    (m, Vector3::new(0.0, 0.0, h.norm() / c.0.norm_squared()))
}

struct Run {
    pos_rms_m: f64,
    vel_rms_mps: f64,
    att_rms_rad: f64,
    /// Mean of the position NEES (3 expected for a consistent filter).
    pos_nees: f64,
}

fn run(model: ProcessModel, noise_asd: f64) -> Run {
    let n = (MU / R0.powi(3)).sqrt();
    let period = std::f64::consts::TAU / n;
    let ref_rpy = [0.3, -0.2, 1.0];
    let params = Params {
        process_model: model,
        mean_motion_radps: n,
        lvlh_from_reference_rpy_rad: ref_rpy,
        linear_accel_noise_mps2_per_sqrt_hz: noise_asd,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: noise_asd,
        initial_angular_accel_noise_radps2_per_sqrt_hz: noise_asd,
        angular_accel_noise_radps2_per_sqrt_hz: noise_asd,
        reinit_timeout_s: 600.0,
        ..Params::default()
    };
    let lvlh_from_ref = *UnitQuaternion::from_euler_angles(ref_rpy[0], ref_rpy[1], ref_rpy[2])
        .to_rotation_matrix()
        .matrix();
    let ref_from_lvlh = lvlh_from_ref.transpose();
    // Chaser on a circular equatorial orbit; target offset in LVLH with a slow drifting relative orbit.
    let mut chaser: State6 = (
        Vector3::new(R0, 0.0, 0.0),
        Vector3::new(0.0, (MU / R0).sqrt(), 0.0),
    );
    let rho0 = Vector3::new(12.0, -25.0, 6.0);
    let rho_dot0 = Vector3::new(0.004, -2.0 * n * rho0.x + 0.0015, -0.002);
    let (c0, w0) = lvlh(&chaser);
    let mut target: State6 = (
        chaser.0 + c0.transpose() * rho0,
        chaser.1 + c0.transpose() * (rho_dot0 + w0.cross(&rho0)),
    );
    // Target tumbling torque-free (spherical body): constant inertial body rate.
    let eci_from_target0 = UnitQuaternion::from_euler_angles(0.5, 1.0, -2.0);
    let w_target = Vector3::new(0.01, -0.02, 0.015);

    let mut f = PoseFilter::new(&params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1988);
    let noise = Noise::matcher();
    let (mut se_p, mut se_v, mut se_a, mut nees, mut count) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let h = 1.0;
    let steps = period.ceil() as usize;
    for k in 0..=steps {
        let t = k as f64 * h;
        if k > 0 {
            chaser = rk4(&chaser, h);
            target = rk4(&target, h);
        }
        let (c, w) = lvlh(&chaser);
        let rho = c * (target.0 - chaser.0);
        let rho_dot = c * (target.1 - chaser.1) - w.cross(&rho);
        let p = ref_from_lvlh * rho;
        let v = ref_from_lvlh * rho_dot;
        let lvlh_from_eci =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c));
        let ref_from_lvlh_q =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ref_from_lvlh));
        let q = ref_from_lvlh_q * lvlh_from_eci * eci_from_target0 * so3::exp(&(w_target * t));
        // Measurements at 1 Hz, with a 120 s gap every 1000 s (the matcher losing the target).
        if k % 1000 >= 120 || k < 1000 {
            let _ = f.process(&noise.measure(&mut rng, t, &p, &q));
        }
        if k >= 300 {
            let e = f.estimate(t).unwrap();
            se_p += (e.state.position_m - p).norm_squared();
            se_v += (e.state.velocity_mps - v).norm_squared();
            se_a += so3::log(&(q * e.state.attitude.inverse())).norm_squared();
            let ep = p - e.state.position_m;
            let ppos = e.covariance.fixed_view::<3, 3>(0, 0).into_owned();
            nees += ep.dot(&ppos.cholesky().unwrap().solve(&ep));
            count += 1;
        }
    }
    let c = count as f64;
    Run {
        pos_rms_m: (se_p / c).sqrt(),
        vel_rms_mps: (se_v / c).sqrt(),
        att_rms_rad: (se_a / c).sqrt(),
        pos_nees: nees / c,
    }
}

/// Same measurements, same process noise: CW wins by orders of magnitude. The constant-velocity filter
/// is also given 10× and 100× the process noise (its best tuning lies in between): CW still wins.
#[test]
fn clohessy_wiltshire_tracks_two_body_truth_better_than_constant_velocity() {
    let cw = run(ProcessModel::ClohessyWiltshire, 1e-5);
    let report = |name: &str, r: &Run| {
        eprintln!(
            "one orbit vs RK4 two-body truth, {name}: position RMS {:.4} m, velocity RMS {:.2e} m/s, attitude RMS {:.4} deg, mean position NEES {:.2}",
            r.pos_rms_m,
            r.vel_rms_mps,
            r.att_rms_rad.to_degrees(),
            r.pos_nees
        )
    };
    report("CW, q = 1e-5", &cw);
    for asd in [1e-5, 1e-4, 1e-3] {
        let cv = run(ProcessModel::ConstantVelocity, asd);
        report(&format!("CV, q = {asd:e}"), &cv);
        assert!(cw.pos_rms_m < 0.7 * cv.pos_rms_m);
        assert!(cw.vel_rms_mps < 0.7 * cv.vel_rms_mps);
        assert!(cw.att_rms_rad < cv.att_rms_rad);
    }
    // The CW filter stays at the measurement-averaged level (noise ~1.4 cm per axis, averaged over many
    // frames) even through the 120 s gaps.
    assert!(cw.pos_rms_m < 0.02, "CW position RMS {}", cw.pos_rms_m);
    // And its covariance is honest against the two-body truth (3 expected; one run, correlated in time).
    assert!(
        (1.0..6.0).contains(&cw.pos_nees),
        "CW position NEES {}",
        cw.pos_nees
    );
}
