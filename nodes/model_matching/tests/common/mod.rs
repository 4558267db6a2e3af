//! Shared helpers of the integration tests.
#![allow(dead_code, clippy::unwrap_used)]

use model_matching::{MatchParams, Matcher, prepare_library};

pub fn library() -> fts_models::ModelLibrary {
    fts_models::ModelLibrary::load_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/models"))
        .unwrap()
}

pub fn matcher() -> Matcher {
    Matcher::new(
        MatchParams::default(),
        prepare_library(&library(), &[]).unwrap(),
    )
    .unwrap()
}
