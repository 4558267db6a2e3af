//! Identification and pose on frames segmented by the real segmentation library (render -> segment ->
//! FeatureMap -> match), random attitudes over all of SO(3).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{run_trials, segmented_source, summarise};
use model_matching::synthetic::SyntheticScanner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn segmented_frames_identify_the_default_satellite() {
    let m = common::matcher();
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let model = m.models().iter().find(|x| x.id == "box_satellite").unwrap();
    let trials = run_trials(
        &m,
        &model.id,
        &[30.0],
        10,
        0.04,
        &mut rng,
        segmented_source(&scanner, model, &seg),
    );
    let s = summarise(&trials);
    eprintln!("{:#?} >=3 faces: {:?}", s.confusion, s.correct_3faces);
    assert!(
        s.correct_3faces.0 * 10 >= s.correct_3faces.1 * 9,
        "{:?}",
        s.correct_3faces
    );
    let wrong = trials
        .iter()
        .filter(|t| t.identified.as_ref().is_some_and(|i| *i != t.truth_model))
        .count();
    assert!(wrong <= 1, "{wrong} wrong identities");
    let mut att: Vec<f64> = trials
        .iter()
        .filter_map(|t| t.attitude_error_rad)
        .map(f64::to_degrees)
        .collect();
    att.sort_by(f64::total_cmp);
    assert!(
        !att.is_empty() && att[att.len() / 2] <= 0.3,
        "median attitude error {att:?} deg"
    );
}
