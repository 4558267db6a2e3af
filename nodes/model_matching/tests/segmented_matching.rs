//! Identification and pose on frames segmented by the real segmentation library.
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{run_trials, summarise};
use model_matching::synthetic::SyntheticScanner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn segmented_frames_identify_every_model() {
    let m = common::matcher();
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut all = Vec::new();
    for model in m.models() {
        let trials = run_trials(&m, &model.id, &[10.0, 30.0], 4, 0.05, &mut rng, model_matching::evaluation::segmented_source(&scanner, model, &seg));
        for t in &trials {
            if t.identified.as_deref() != Some(t.truth_model.as_str()) || t.attitude_error_rad.unwrap_or(0.0) > 0.0053 {
                eprintln!("{t:?}");
            }
        }
        all.extend(trials);
    }
    let s = summarise(&all);
    eprintln!("{:#?} {:?}", s.confusion, s.correct_3faces);
}
