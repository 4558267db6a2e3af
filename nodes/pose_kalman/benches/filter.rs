//! Criterion benchmark of one predict + update (10 Hz measurements, matcher noise), and of the 50 Hz
//! output path (prediction + Table 1 quantities with 1σ).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{Params, Pose, PoseFilter, PoseMeasurement, ProcessModel, so3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::hint::black_box;

fn measurements(n: usize) -> Vec<PoseMeasurement> {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut g = || {
        Vector3::new(
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
        )
    };
    let mut cov = [0.0; 36];
    for i in 0..3 {
        cov[7 * i] = 0.03f64.powi(2);
        cov[7 * (i + 3)] = 0.2f64.to_radians().powi(2);
    }
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.1;
            let p = Vector3::new(0.5, -0.2, 20.0 - 0.1 * t) + g() * 0.03;
            let q = so3::exp(&(g() * 0.2f64.to_radians()))
                * UnitQuaternion::from_euler_angles(0.3, 0.2, 0.01 * t);
            PoseMeasurement {
                stamp_s: t,
                pose: Pose::new(p, q),
                covariance: cov,
                equivalent_poses: vec![],
                odom_from_reference: None,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let ms = measurements(2000);
    for (name, model) in [
        ("constant_velocity", ProcessModel::ConstantVelocity),
        ("clohessy_wiltshire", ProcessModel::ClohessyWiltshire),
    ] {
        let params = Params {
            process_model: model,
            ..Params::default()
        };
        c.bench_function(&format!("predict_update/{name}"), |b| {
            let mut f = PoseFilter::new(&params).unwrap();
            let mut i = 0usize;
            let mut offset = 0.0;
            b.iter(|| {
                let mut m = ms[i].clone();
                m.stamp_s += offset;
                let r = f.process(black_box(&m));
                i += 1;
                if i == ms.len() {
                    i = 0;
                    offset += 200.0;
                }
                black_box(r)
            })
        });
    }
    let params = Params::default();
    let mut f = PoseFilter::new(&params).unwrap();
    for m in &ms[..100] {
        let _ = f.process(m);
    }
    c.bench_function("estimate_and_docking_quantities", |b| {
        let mut t = 9.9;
        b.iter(|| {
            t += 0.02;
            if t > 10.5 {
                t = 9.9;
            }
            let e = f.estimate(black_box(t)).unwrap();
            black_box((e.docking(), e.body_twist(), e.pose_covariance()))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
