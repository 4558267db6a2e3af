//! Models learnt from scans at known poses: the learnt default satellite is a loadable fts_models file
//! whose bus faces lie on the hand-built ones, carving drops the phantom surfaces the segmentation
//! fitted across parts, and the matcher identifies and localises the hand-built object with it nearly
//! as well as with the hand-built model (issue 5: no 180° flips, attitude error comparable).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{
    Visibility, pose_error, random_pose, segment_synthetic, visible_faces,
};
use model_matching::learn::{LearnSettings, LearntModel, learn};
use model_matching::model::ModelFaceKind;
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchModel, MatchParams, Matcher};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 24 scans of the hand-built satellite at 25 m from a Fibonacci lattice of directions (the
/// `learn_model` setup), learnt and carved. Returns the model and what carving dropped.
fn learn_satellite(
    truth: &MatchModel,
    scanner: &SyntheticScanner,
    rng: &mut ChaCha8Rng,
) -> (LearntModel, usize) {
    let seg = segmentation::SegmentationParams::default();
    let views = 24;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut maps = Vec::new();
    let mut frames = Vec::new();
    for k in 0..views {
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / views as f64;
        let r = (1.0 - z * z).sqrt();
        let d = Vector3::new(
            r * (golden * k as f64).cos(),
            r * (golden * k as f64).sin(),
            z,
        );
        let look = UnitQuaternion::rotation_between(&d, &-Vector3::z()).unwrap();
        let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.random_range(-3.0..3.0));
        let pose = Isometry3::from_parts(Translation3::new(0.0, 0.0, 25.0), roll * look);
        let frame = scanner.render(truth, &pose, rng);
        maps.push((segment_synthetic(scanner, &frame, &seg).unwrap(), pose));
        frames.push((frame.range, pose));
    }
    let s = LearnSettings::default();
    let mut learnt = learn(&maps, &s).unwrap();
    let scans: Vec<_> = frames.iter().map(|(f, p)| (f, *p)).collect();
    let dropped = learnt.carve(&scans, &s);
    (learnt, dropped.len())
}

fn load(learnt: &LearntModel, id: &str) -> fts_models::ObjectModel {
    let dir = std::env::temp_dir().join(format!("mm_learnt_{}_{id}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (yaml, obj) = learnt.to_files(id, "learnt in a test", "learnt.obj", &[]);
    std::fs::write(dir.join("learnt.obj"), obj).unwrap();
    std::fs::write(dir.join("learnt.yaml"), yaml).unwrap();
    let model = fts_models::ObjectModel::from_yaml_file(dir.join("learnt.yaml")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    model
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn learnt_satellite_is_a_usable_model() {
    let lib = common::library();
    let hand = lib.get("box_satellite").unwrap();
    let truth = MatchModel::new(hand).unwrap();
    let scanner = SyntheticScanner::default();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (learnt, dropped) = learn_satellite(&truth, &scanner, &mut rng);
    // Every bus face of the hand-built model is learnt: a plane with the same normal within 2 deg and
    // offset within 3 cm (the noise at 25 m averages down over thousands of points).
    for (n, d) in [
        (Vector3::x(), 0.75),
        (-Vector3::x(), 0.75),
        (Vector3::y(), 0.65),
        (-Vector3::y(), 0.65),
        (Vector3::z(), 0.8),
        (-Vector3::z(), 0.8),
    ] {
        let found = learnt
            .planes
            .iter()
            .any(|p| p.normal.angle(&n) < 2f64.to_radians() && (p.offset_m - d).abs() < 0.03);
        assert!(found, "bus face {n:?} at {d} m not learnt");
    }
    // The asymmetric parts are learnt: both array wings with their different spans (+y to 4.25 m,
    // -y to -3.25 m), and the docking port face at x = 0.95 m.
    let span = |sign: f64| {
        learnt
            .planes
            .iter()
            .filter(|p| p.normal.x.abs() > 0.99 && p.offset_m.abs() < 0.05)
            .flat_map(|p| p.polygon.iter().map(|v| sign * v.y))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    assert!((span(1.0) - 4.25).abs() < 0.1, "+y wing to {}", span(1.0));
    assert!(
        (span(-1.0) - 3.25).abs() < 0.1,
        "-y wing to {}",
        -span(-1.0)
    );
    assert!(
        learnt
            .planes
            .iter()
            .any(|p| p.normal.x > 0.99 && (p.offset_m - 0.95).abs() < 0.03),
        "docking port face not learnt"
    );
    // Phantoms: without carving the segmentation's cylinders across the dish, mast and bus edge hang in
    // space (4 on this set); every cylinder kept is a docking port copy (r = 0.25 m on the +x axis).
    assert!(dropped >= 1, "carving dropped nothing");
    for c in &learnt.cylinders {
        assert!(
            (c.radius_m - 0.25).abs() < 0.05 && c.axis.x.abs() > 0.95 && c.center.x > 0.7,
            "phantom cylinder kept: {c:?}"
        );
    }
    let learnt_mm = MatchModel::new(&load(&learnt, "box_satellite")).unwrap();
    assert!(
        learnt_mm
            .faces
            .iter()
            .filter(|f| matches!(f.kind, ModelFaceKind::Plane { .. }))
            .count()
            >= 10
    );
}

/// The learnt model localises the default satellite nearly as well as the hand-built one: frames of
/// the hand-built object at 10 and 30 m through the segmentation library, matched once with the
/// hand-built model in the library and once with the learnt one in its place (views with at least 3
/// visible faces, the identification target's condition).
///
/// Measured (`match_eval --learnt`, 40 views per range, seed 1): hand-built attitude median / p95
/// 0.024° / 0.045° at 10 m, 0.040° / 0.084° at 30 m, no flips; learnt (carved) 0.032° / (flips) at
/// 10 m, 0.081° / 0.232° at 30 m, 3 + 1 flips of 80 (before carving 13 + 12). The learnt faces are
/// fitted to noisy points (σ = 5 mm + 0.02 % of range, 11 mm at 30 m) and their hulls are a few cm off
/// the true outlines, so its attitude error is about twice the hand-built one. Asserted: at most one
/// flip in the 16 frames, and the learnt median within 3× the hand-built one plus 0.05° and below the
/// paper's 0.3°, and no more views missed than with the hand-built model.
#[test]
fn learnt_satellite_localises_nearly_as_well_as_the_hand_built_one() {
    let lib = common::library();
    let hand = lib.get("box_satellite").unwrap();
    let truth = MatchModel::new(hand).unwrap();
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (learnt, _) = learn_satellite(&truth, &scanner, &mut rng);
    let others = ["cubesat_3u", "hex_satellite", "truss_strut"];
    let library = |first: MatchModel| {
        let mut models = vec![first];
        for id in others {
            models.push(MatchModel::new(lib.get(id).unwrap()).unwrap());
        }
        Matcher::new(MatchParams::default(), models).unwrap()
    };
    let with_learnt = library(MatchModel::new(&load(&learnt, "box_satellite")).unwrap());
    let with_hand = library(MatchModel::new(hand).unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut att_learnt, mut att_hand) = (Vec::new(), Vec::new());
    let (mut flips, mut missed_learnt, mut missed_hand) = (0, 0, 0);
    let n_per_range = 8;
    for range_m in [10.0, 30.0] {
        for _ in 0..n_per_range {
            let pose = random_pose(&mut rng, range_m, 0.03);
            let frame = scanner.render(&truth, &pose, &mut rng);
            let faces = visible_faces(
                &frame.labels,
                scanner.width,
                scanner.height,
                &Visibility::default(),
            );
            if faces < 3 {
                continue;
            }
            let map = segment_synthetic(&scanner, &frame, &seg).unwrap();
            let (scene, _) = model_matching::convert::scene_from_feature_map(&map).unwrap();
            for (matcher, att) in [(&with_learnt, &mut att_learnt), (&with_hand, &mut att_hand)] {
                let out = matcher.match_frame(&scene, Some(&frame.range), None);
                match (out.matched, &out.best) {
                    (true, Some(b)) if b.model_id == "box_satellite" => {
                        let (a, _) = pose_error(&b.equivalent_poses, &pose);
                        if a > 90f64.to_radians() && std::ptr::eq(matcher, &with_learnt) {
                            flips += 1;
                        } else {
                            att.push(a.to_degrees());
                        }
                    }
                    _ => {
                        eprintln!(
                            "miss at {range_m} m ({faces} faces, {} surfaces, {}): {}",
                            scene.surfaces.len(),
                            if std::ptr::eq(matcher, &with_learnt) {
                                "learnt"
                            } else {
                                "hand-built"
                            },
                            out.reason
                        );
                        if std::ptr::eq(matcher, &with_learnt) {
                            missed_learnt += 1;
                        } else {
                            missed_hand += 1;
                        }
                    }
                }
            }
        }
    }
    let med_l = percentile(&mut att_learnt, 0.5);
    let med_h = percentile(&mut att_hand, 0.5);
    eprintln!(
        "attitude error median: learnt {med_l:.3} deg ({} frames, {flips} flips, {missed_learnt} misses), hand-built {med_h:.3} deg ({} frames, {missed_hand} misses)",
        att_learnt.len(),
        att_hand.len()
    );
    assert!(flips <= 1, "{flips} flipped poses with the learnt model");
    // A view the segmentation reduces to fewer than 2 surfaces is lost to both models alike.
    assert!(
        missed_learnt <= missed_hand,
        "learnt model missed {missed_learnt} views, the hand-built one {missed_hand}"
    );
    assert!(
        med_l <= 3.0 * med_h + 0.05 && med_l <= 0.3,
        "learnt attitude median {med_l:.3} deg against hand-built {med_h:.3} deg"
    );
}
