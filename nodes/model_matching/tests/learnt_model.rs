//! Models learnt from scans at known poses: the learnt default satellite is a loadable fts_models file
//! whose bus faces lie on the hand-built ones, and the matcher identifies and localises the hand-built
//! object with it.
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{pose_error, random_pose, segment_synthetic};
use model_matching::learn::{LearnSettings, learn};
use model_matching::model::ModelFaceKind;
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchModel, MatchParams, Matcher};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn learnt_satellite_is_a_usable_model() {
    let lib = common::library();
    let hand = lib.get("box_satellite").unwrap();
    let truth = MatchModel::new(hand).unwrap();
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let views = 24;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut maps = Vec::new();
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
        let frame = scanner.render(&truth, &pose, &mut rng);
        maps.push((segment_synthetic(&scanner, &frame, &seg).unwrap(), pose));
    }
    let learnt = learn(&maps, &LearnSettings::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("mm_learnt_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (yaml, obj) = learnt.to_files("box_satellite", "learnt in a test", "learnt.obj", &[]);
    std::fs::write(dir.join("learnt.obj"), obj).unwrap();
    std::fs::write(dir.join("learnt.yaml"), yaml).unwrap();
    let model = fts_models::ObjectModel::from_yaml_file(dir.join("learnt.yaml")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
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
    let learnt_mm = MatchModel::new(&model).unwrap();
    assert!(
        learnt_mm
            .faces
            .iter()
            .filter(|f| matches!(f.kind, ModelFaceKind::Plane { .. }))
            .count()
            >= 10
    );
    // Matching frames of the hand-built object with the learnt model in the library.
    let mut models = vec![learnt_mm];
    for id in ["cubesat_3u", "hex_satellite", "truss_strut"] {
        models.push(MatchModel::new(lib.get(id).unwrap()).unwrap());
    }
    let matcher = Matcher::new(MatchParams::default(), models).unwrap();
    let mut ok = 0;
    let n = 8;
    for _ in 0..n {
        let pose = random_pose(&mut rng, 30.0, 0.03);
        let frame = scanner.render(&truth, &pose, &mut rng);
        let map = segment_synthetic(&scanner, &frame, &seg).unwrap();
        let (scene, _) = model_matching::convert::scene_from_feature_map(&map).unwrap();
        let out = matcher.match_frame(&scene, Some(&frame.range), None);
        if let (true, Some(b)) = (out.matched, &out.best) {
            let (att, pos) = pose_error(&b.equivalent_poses, &pose);
            if b.model_id == "box_satellite" && att < 1f64.to_radians() && pos < 0.3 {
                ok += 1;
            }
        }
    }
    eprintln!(
        "learnt model: {ok}/{n} frames identified and localised within 1 deg / 0.3 m at 30 m"
    );
    assert!(
        ok >= 6,
        "learnt model identified and localised on {ok}/{n} frames only"
    );
}
