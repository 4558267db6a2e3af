//! End-to-end on synthetic frames with ideal segmentation: render -> ideal feature map (planes fitted to
//! the noisy points) -> FeatureMap message -> Scene -> match. Random attitudes over all of SO(3).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{run_trials, summarise, synthetic_source};
use model_matching::synthetic::SyntheticScanner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn identifies_and_localises_the_satellites_at_random_attitudes() {
    let m = common::matcher();
    let scanner = SyntheticScanner::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut all = Vec::new();
    for model in m.models() {
        all.extend(run_trials(
            &m,
            &model.id,
            &[10.0, 30.0],
            4,
            0.05,
            &mut rng,
            synthetic_source(&scanner, model),
        ));
    }
    let s = summarise(&all);
    eprintln!("{:#?} >=3 faces: {:?}", s.confusion, s.correct_3faces);
    // Never a wrong identity; at most 1 in 8 views with >= 3 faces unmatched (the cubesat is 7 px wide at
    // 10 m and the satellites overfill the 20 deg field at 10 m).
    let wrong = all
        .iter()
        .filter(|t| t.identified.as_ref().is_some_and(|i| *i != t.truth_model))
        .count();
    assert_eq!(wrong, 0);
    assert!(
        s.correct_3faces.0 * 8 >= s.correct_3faces.1 * 7,
        "{:?}",
        s.correct_3faces
    );
    // Table 1 within 100 ft: attitude <= 0.3 deg, position <= 1 % of range, for the two satellites.
    for t in all
        .iter()
        .filter(|t| t.truth_model.ends_with("satellite") && t.visible_faces >= 3)
    {
        let (Some(a), Some(p)) = (t.attitude_error_rad, t.position_error_m) else {
            panic!("unmatched {t:?}")
        };
        assert!(a.to_degrees() <= 0.3, "{t:?}");
        assert!(p <= 0.01 * t.range_m, "{t:?}");
    }
}
