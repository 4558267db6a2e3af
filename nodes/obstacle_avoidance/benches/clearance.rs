#![allow(missing_docs)]
//! Full-arm check (every link of both arms, body and scanner against occupancy, plus self-collision
//! of all checked link pairs) against 50,000 occupied 5 cm voxels, at seeded random configurations.
//! - `slab_50k`: a 5 m x 5 m docking-target face, 5 voxels thick, 0.3 m beyond the straight arms'
//!   finger tips;
//! - `clutter_50k`: 50,000 voxels scattered uniformly in a 5 x 5 x 4 m box around the robot
//!   (outside the padded robot at the default pose).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Point3;
use obstacle_avoidance::{
    CheckConfig, Checker, JointPositions, MeshResolver, ObstacleIndex, RobotModel, SelfFilter,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn center(v: [i32; 3]) -> Point3<f32> {
    Point3::new(
        (v[0] as f32 + 0.5) * 0.05,
        (v[1] as f32 + 0.5) * 0.05,
        (v[2] as f32 + 0.5) * 0.05,
    )
}

fn bench(c: &mut Criterion) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/fts_telerobot.urdf");
    let model = RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).expect("URDF");
    let checker =
        Checker::new(model.clone(), "base_link", CheckConfig::default()).expect("checker");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // Configurations: arms moved within +-0.6 rad of straight ahead (the working posture).
    let configs: Vec<JointPositions> = (0..64)
        .map(|_| {
            let mut q = model.default_positions();
            for (k, j) in model.joints().iter().enumerate() {
                if j.is_independent() {
                    let (lo, hi) = j.limits.unwrap_or((-3.0, 3.0));
                    q.0[k] = rng.random_range(-0.6f64..0.6).clamp(lo, hi);
                }
            }
            model.resolve_mimics(&mut q);
            q
        })
        .collect();

    let mut slab = Vec::with_capacity(50_000);
    for x in 0..5 {
        for y in -50..50 {
            for z in -50..50 {
                slab.push(center([52 + x, y, z]));
            }
        }
    }
    let poses = model.forward_kinematics(&model.default_positions());
    let filter = SelfFilter::new(&model, &poses, 0.05);
    let mut clutter = Vec::with_capacity(50_000);
    let mut seen = std::collections::HashSet::new();
    while clutter.len() < 50_000 {
        let v = [
            rng.random_range(-20..80),
            rng.random_range(-50..50),
            rng.random_range(-40..40),
        ];
        let pc = center(v);
        if seen.insert(v) && !filter.contains(&pc) {
            clutter.push(pc);
        }
    }
    let mut g = c.benchmark_group("full_arm_check");
    g.throughput(Throughput::Elements(1));
    for (name, vox) in [("slab_50k", &slab), ("clutter_50k", &clutter)] {
        let idx = ObstacleIndex::from_centers(0.05, vox);
        assert_eq!(idx.occupied_count(), 50_000);
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % configs.len();
                black_box(checker.check(black_box(&idx), &configs[k], false))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
