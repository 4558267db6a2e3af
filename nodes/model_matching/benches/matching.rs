//! Per-frame matching time on the default scene: the box satellite at 30 m, random attitude, frame
//! rendered by the crate's synthetic scanner (256 x 256 px, 20 deg) and segmented by the segmentation
//! library. Acquisition = exhaustive over the whole library; tracking = seeded by a prediction 1 deg
//! and 5 cm off the truth.
#![allow(missing_docs)] // criterion_group! generates an undocumented function.

use criterion::{Criterion, criterion_group, criterion_main};
use model_matching::evaluation::{random_pose, segment_synthetic};
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchParams, Matcher, Prediction, prepare_library};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/models");
    let lib = fts_models::ModelLibrary::load_dir(dir).expect("model library");
    let matcher = Matcher::new(
        MatchParams::default(),
        prepare_library(&lib, &[]).expect("models"),
    )
    .expect("matcher");
    let model = matcher
        .models()
        .iter()
        .find(|m| m.id == "box_satellite")
        .expect("box_satellite");
    let scanner = SyntheticScanner::default();
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let truth = random_pose(&mut rng, 30.0, 0.02);
    let frame = scanner.render(model, &truth, &mut rng);
    let map = segment_synthetic(
        &scanner,
        &frame,
        &segmentation::SegmentationParams::default(),
    )
    .expect("segmentation");
    let (scene, _) = model_matching::convert::scene_from_feature_map(&map).expect("feature map");
    let out = matcher.match_frame(&scene, Some(&frame.range), None);
    assert!(out.matched, "bench scene must match: {}", out.reason);
    let predicted = Isometry3::from_parts(
        Translation3::from(truth.translation.vector + Vector3::new(0.05, -0.03, 0.02)),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1f64.to_radians()) * truth.rotation,
    );
    let prediction = Prediction {
        model_id: "box_satellite".into(),
        scanner_from_target: predicted,
        motion: None,
    };
    let tracked = matcher.match_frame(&scene, Some(&frame.range), Some(&prediction));
    assert!(
        tracked.matched && tracked.mode == model_matching::Mode::Tracking,
        "{}",
        tracked.reason
    );
    c.bench_function("acquisition_box_satellite_30m", |b| {
        b.iter(|| black_box(matcher.match_frame(black_box(&scene), Some(&frame.range), None)))
    });
    c.bench_function("tracking_box_satellite_30m", |b| {
        b.iter(|| {
            black_box(matcher.match_frame(black_box(&scene), Some(&frame.range), Some(&prediction)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
