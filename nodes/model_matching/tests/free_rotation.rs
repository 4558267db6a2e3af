//! Law: a rotation the matched surfaces leave free is settled by the range points, not by where the
//! feature fit happened to start. The truss strut at 10 m is often segmented as its tube (a
//! cylinder and planar strips) plus end faces: they fix the axis and the axial position, not the
//! roll about the axis, which only the small square end fittings determine. From the feature fit's
//! one start the point refinement settled 24–45° off about the axis in 4 of 39 match_eval views
//! (reported 1σ 0.4–0.8°); with `free_rotation_starts` (16 starts about the free axis, verified on
//! the range points) 2 of 39 remain. On the test's views (4 seeds × 40, 141 with ≥ 3 visible faces)
//! 7 of 141 are more than 10° off from the one start, 3 of 141 with the starts: the remaining ones
//! are views where the verification itself prefers the wrong roll (a fitting's few pixels).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::{run_trials, segmented_source};
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchParams, Matcher, prepare_library};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Views of the strut at 10 m identified with >= 3 visible faces, and how many of them are more
/// than 10 deg off (modulo the strut's symmetry).
fn roll_failures(starts: usize) -> (usize, usize) {
    let params = MatchParams {
        free_rotation_starts: starts,
        ..MatchParams::default()
    };
    // The strut alone: identification is not the question here (tests/segmented_identification.rs).
    let only = ["truss_strut".to_string()];
    let m = Matcher::new(params, prepare_library(&common::library(), &only).unwrap()).unwrap();
    let strut = m.models().iter().find(|x| x.id == "truss_strut").unwrap();
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut trials = Vec::new();
    for seed in 1..=4 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        trials.extend(run_trials(
            &m,
            "truss_strut",
            &[10.0],
            40,
            2.5f64.to_radians(),
            &mut rng,
            segmented_source(&scanner, strut, &seg),
        ));
    }
    let seen: Vec<f64> = trials
        .iter()
        .filter(|t| t.visible_faces >= 3)
        .filter_map(|t| t.attitude_error_rad)
        .collect();
    let bad = seen.iter().filter(|e| **e > 10f64.to_radians()).count();
    eprintln!(
        "free_rotation_starts {starts}: {bad} of {} views > 10 deg off, errors {:?}",
        seen.len(),
        seen.iter()
            .filter(|e| **e > 1f64.to_radians())
            .map(|e| e.to_degrees())
            .collect::<Vec<_>>()
    );
    (seen.len(), bad)
}

#[test]
fn strut_roll_is_settled_by_the_range_points() {
    let (n, with_starts) = roll_failures(16);
    let (n1, without) = roll_failures(1);
    assert!(n >= 25 && n1 >= 25, "only {n} / {n1} identified views");
    // At most 1 in 20 views may still settle off (the fittings' pixels too few to decide).
    assert!(
        with_starts * 20 <= n,
        "{with_starts} of {n} views > 10 deg off"
    );
    assert!(
        without > with_starts,
        "the views do not exercise the free roll: {without} without the starts, {with_starts} with"
    );
}
