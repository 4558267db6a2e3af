#![allow(missing_docs)]
//! Occupancy insertion with ray clearing (points/s). Scans come from the telerobot's scanner
//! (URDF pose), 256 x 256 pixels over +-45 deg, integrated into a persistent map (steady state: each
//! iteration is the next frame, 0.1 s later).
//! - `structured`: a background shell at 5 m and three spheres at 1.5-3 m (coherent rays);
//! - `random_1_5m`: independent uniform ranges in [1, 5] m (incoherent, worst case for caches).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use obstacle_avoidance::{
    MeshResolver, OccupancyConfig, OccupancyMap, RangeScan, RobotModel, SelfFilter,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 256;
const H: usize = 256;

fn angles() -> (Vec<f64>, Vec<f64>) {
    let half = 45f64.to_radians();
    let az = (0..W)
        .map(|j| -half + 2.0 * half * (j as f64 + 0.5) / W as f64)
        .collect();
    let el = (0..H)
        .map(|i| half - 2.0 * half * (i as f64 + 0.5) / H as f64)
        .collect();
    (az, el)
}

fn structured(az: &[f64], el: &[f64]) -> Vec<f32> {
    let spheres = [
        (Vector3::new(0.3, -0.2, 2.0), 0.5),
        (Vector3::new(-0.6, 0.3, 1.5), 0.3),
        (Vector3::new(0.8, 0.4, 3.0), 0.8),
    ];
    let mut r = vec![5.0f32; W * H];
    for i in 0..H {
        for j in 0..W {
            let d = Vector3::new(
                el[i].cos() * az[j].sin(),
                -el[i].sin(),
                el[i].cos() * az[j].cos(),
            );
            let mut best = 5.0f64;
            for (c, rad) in &spheres {
                let b = -d.dot(c);
                let disc = b * b - (c.norm_squared() - rad * rad);
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 && t < best {
                        best = t;
                    }
                }
            }
            r[i * W + j] = best as f32;
        }
    }
    r
}

fn bench(c: &mut Criterion) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/fts_telerobot.urdf");
    let model = RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).expect("URDF");
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").expect("frame")];
    let filter = SelfFilter::new(&model, &poses, 0.05);
    let (az, el) = angles();
    let rowq: Vec<UnitQuaternion<f64>> = (0..H)
        .map(|i| UnitQuaternion::from_euler_angles(0.0, (i as f64 - 128.0) * 1e-4, 0.0))
        .collect();
    let sigma = vec![0.01f32; W * H];
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let random: Vec<f32> = (0..W * H).map(|_| rng.random_range(1.0..5.0)).collect();
    let scenes = [
        ("structured", structured(&az, &el)),
        ("random_1_5m", random),
    ];
    let mut g = c.benchmark_group("occupancy_insert");
    g.throughput(Throughput::Elements((W * H) as u64));
    g.sample_size(20);
    for (name, ranges) in &scenes {
        let mut map = OccupancyMap::new(OccupancyConfig::default());
        let mut stamp = 0.0;
        g.bench_function(*name, |b| {
            b.iter(|| {
                stamp += 0.1;
                let scan = RangeScan {
                    width: W,
                    height: H,
                    range_m: ranges,
                    range_sigma_m: Some(&sigma),
                    column_azimuth_rad: &az,
                    row_elevation_rad: &el,
                    row_reference_from_scanner: &rowq,
                    stamp_s: stamp,
                };
                black_box(
                    map.insert_scan(black_box(&scan), &opt, &filter)
                        .expect("scan"),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
