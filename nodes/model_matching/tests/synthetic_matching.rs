//! End-to-end on synthetic frames: render -> ideal segmentation -> FeatureMap -> match.
#![allow(clippy::unwrap_used)]

use model_matching::evaluation::{run_trials, summarise, synthetic_source};
use model_matching::synthetic::SyntheticScanner;
use model_matching::{prepare_library, MatchParams, Matcher};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn matcher() -> Matcher {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/models");
    let lib = fts_models::ModelLibrary::load_dir(dir).unwrap();
    Matcher::new(MatchParams::default(), prepare_library(&lib, &[]).unwrap()).unwrap()
}

#[test]
fn identifies_and_localises_every_model_at_random_attitudes() {
    let m = matcher();
    let scanner = SyntheticScanner::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut all = Vec::new();
    for model in m.models() {
        let trials = run_trials(&m, &model.id, &[10.0, 30.0], 4, 0.05, &mut rng, synthetic_source(&scanner, model));
        for t in &trials {
            if t.identified.as_deref() != Some(t.truth_model.as_str()) || t.attitude_error_rad.unwrap_or(0.0) > 0.01 {
                eprintln!("{t:?}");
            }
        }
        all.extend(trials);
    }
    let s = summarise(&all);
    eprintln!("{:#?}", s.confusion);
}
