//! The filter improves on raw single-frame measurements for every Table 1 quantity, on synthetic
//! measurements with the model matcher's single-frame accuracy (1 cm + 0.1% of range per axis, 0.2 deg per
//! axis) at 10–30 m. Raw rates are the paper's "difference from measurement to measurement".
//! Run with `--nocapture` for the table of figures.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Noise, Truth, propagate_truth};
use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{Params, PoseFilter, TABLE1_LEN, so3, table1_values};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const NAMES: [&str; TABLE1_LEN] = [
    "range [m]",
    "range rate [m/s]",
    "azimuth [deg]",
    "elevation [deg]",
    "azimuth rate [deg/s]",
    "elevation rate [deg/s]",
    "roll [deg]",
    "pitch [deg]",
    "yaw [deg]",
    "attitude rate x [deg/s]",
    "attitude rate y [deg/s]",
    "attitude rate z [deg/s]",
];

/// The paper's Table 1 accuracy column, for reading the figures (not asserted: the synthetic noise is
/// an assumption, the full-pipeline check belongs to the evaluation issue).
const TABLE1: [&str; TABLE1_LEN] = [
    "1% of range to 0.016 ft (4.9 mm)",
    "0.7% of range^(1/3) to 0.01 ft/s (3 mm/s)",
    "0.05 deg",
    "0.05 deg",
    "0.003 deg/s",
    "0.003 deg/s",
    "0.3 deg within 100 ft",
    "0.3 deg within 100 ft",
    "0.3 deg within 100 ft",
    "0.01 deg/s within 100 ft",
    "0.01 deg/s within 100 ft",
    "0.01 deg/s within 100 ft",
];

struct Figures {
    raw: [f64; TABLE1_LEN],
    filtered: [f64; TABLE1_LEN],
    sigma: [f64; TABLE1_LEN],
}

/// Truth wander (white accelerations, ASD) and the filter's process noise.
#[derive(Clone, Copy)]
struct Wander {
    truth_accel: f64,
    truth_ang_accel: f64,
    filter_accel: f64,
    filter_ang_accel: f64,
}

const DEFAULT_WANDER: Wander = Wander {
    truth_accel: 0.002,
    truth_ang_accel: 0.001,
    filter_accel: 0.002,
    filter_ang_accel: 0.001,
};

/// A truly torque-free, unforced target (the paper's free-floating satellite) and a filter tuned for it.
const QUIET: Wander = Wander {
    truth_accel: 0.0,
    truth_ang_accel: 0.0,
    filter_accel: 1e-4,
    filter_ang_accel: 1e-5,
};

fn scenario(start_range_m: f64, end_range_m: f64, seed: u64, w: Wander) -> Figures {
    let params = Params {
        linear_accel_noise_mps2_per_sqrt_hz: w.filter_accel,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: w.filter_accel,
        initial_angular_accel_noise_radps2_per_sqrt_hz: w.filter_ang_accel,
        angular_accel_noise_radps2_per_sqrt_hz: w.filter_ang_accel,
        ..Params::default()
    };
    let body = {
        let [r, p, y] = params.body_from_reference_rpy_rad;
        UnitQuaternion::from_euler_angles(r, p, y)
    };
    let duration = 100.0;
    let dt = 0.1;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Truth {
        p: Vector3::new(0.8, -0.5, start_range_m),
        v: Vector3::new(-0.005, 0.004, (end_range_m - start_range_m) / duration),
        // Roll/pitch/yaw away from the pitch = ±90° singularity of the Euler output.
        q: body.inverse() * UnitQuaternion::from_euler_angles(0.4, 0.2, -0.3),
        w: Vector3::new(0.3, -0.2, 0.5f64) * 1f64.to_radians(),
    };
    let noise = Noise::matcher();
    let mut f = PoseFilter::new(&params).unwrap();
    let mut prev_raw: Option<(Vector3<f64>, UnitQuaternion<f64>)> = None;
    let mut se_raw = [0.0; TABLE1_LEN];
    let mut se_f = [0.0; TABLE1_LEN];
    let mut sum_sigma = [0.0; TABLE1_LEN];
    let mut n = 0usize;
    let steps = (duration / dt) as usize;
    for k in 0..=steps {
        let t = k as f64 * dt;
        if k > 0 {
            propagate_truth(&mut rng, &mut x, dt, w.truth_accel, w.truth_ang_accel, 10);
        }
        let m = noise.measure(&mut rng, t, &x.p, &x.q);
        let _ = f.process(&m);
        let pm = m.pose.position_m;
        let qm = UnitQuaternion::new_normalize(m.pose.orientation);
        let truth = table1_values(&x.p, &x.v, &x.q, &x.w, &body);
        if let Some((pp, qp)) = prev_raw
            && t >= 5.0
        {
            {
                // Raw: single-frame pose, rates by differencing consecutive frames.
                let vr = (pm - pp) / dt;
                let wr = so3::log(&(qp.inverse() * qm)) / dt;
                let raw = table1_values(&pm, &vr, &qm, &wr, &body);
                let raw_prev = table1_values(&pp, &vr, &qp, &wr, &body);
                let mut raw = raw;
                // Bearing and range rates from the differenced bearings and ranges themselves.
                raw[1] = (raw[0] - raw_prev[0]) / dt;
                raw[4] = so3::wrap_angle(raw[2] - raw_prev[2]) / dt;
                raw[5] = (raw[3] - raw_prev[3]) / dt;
                let e = f.estimate(t).unwrap();
                let d = e.docking();
                let est = [
                    d.range_m,
                    d.range_rate_mps,
                    d.azimuth_rad,
                    d.elevation_rad,
                    d.azimuth_rate_radps,
                    d.elevation_rate_radps,
                    d.roll_rad,
                    d.pitch_rad,
                    d.yaw_rad,
                    d.attitude_rate_radps[0],
                    d.attitude_rate_radps[1],
                    d.attitude_rate_radps[2],
                ];
                for i in 0..TABLE1_LEN {
                    se_raw[i] += so3::wrap_angle(raw[i] - truth[i]).powi(2);
                    se_f[i] += so3::wrap_angle(est[i].value - truth[i]).powi(2);
                    sum_sigma[i] += est[i].sigma;
                }
                n += 1;
            }
        }
        prev_raw = Some((pm, qm));
    }
    let c = n as f64;
    Figures {
        raw: se_raw.map(|s| (s / c).sqrt()),
        filtered: se_f.map(|s| (s / c).sqrt()),
        sigma: sum_sigma.map(|s| s / c),
    }
}

#[test]
fn filter_improves_on_raw_measurements_for_every_table1_quantity() {
    for (name, a, b, seed, wander) in [
        ("hold at 10 m", 10.0, 10.0, 10, DEFAULT_WANDER),
        ("hold at 30 m", 30.0, 30.0, 30, DEFAULT_WANDER),
        ("approach 30 -> 10 m", 30.0, 10.0, 3010, DEFAULT_WANDER),
        (
            "approach 30 -> 10 m, torque-free unforced truth, filter q = 1e-4 / 1e-5",
            30.0,
            10.0,
            3011,
            QUIET,
        ),
    ] {
        let fig = scenario(a, b, seed, wander);
        eprintln!("\n{name} (10 Hz, 1 cm + 0.1% range, 0.2 deg per axis; after 5 s):");
        eprintln!(
            "{:<26} {:>12} {:>12} {:>12}   Table 1 accuracy",
            "quantity (RMS error)", "raw", "filtered", "mean 1σ"
        );
        for (i, quantity) in NAMES.iter().enumerate() {
            let k = if i >= 2 { 1f64.to_degrees() } else { 1.0 };
            eprintln!(
                "{:<26} {:>12.5} {:>12.5} {:>12.5}   {}",
                quantity,
                fig.raw[i] * k,
                fig.filtered[i] * k,
                fig.sigma[i] * k,
                TABLE1[i]
            );
            assert!(
                fig.filtered[i] < fig.raw[i],
                "{name}: {} filtered {} raw {}",
                NAMES[i],
                fig.filtered[i],
                fig.raw[i]
            );
            // Honest 1σ: the RMS error is within a factor 2 of the reported sigma.
            let ratio = fig.filtered[i] / fig.sigma[i];
            assert!(
                (0.5..2.0).contains(&ratio),
                "{name}: {} RMS/σ = {ratio}",
                NAMES[i]
            );
        }
    }
}
