//! Law: tracking with a correct prediction does not return a pose turned far from it. On
//! cooperative_targets the box satellite is seen nearly face-on at 20 m: every visible face (bus
//! +x, both solar arrays, the docking port) has its normal near the line of sight, so the face
//! normals leave the rotation about it free, and the two coplanar arrays pass the normal and
//! distance gates for each other. The matcher used to fit every interpretation from the
//! three-point construction and gate only the normals: 1 frame in 6 came out turned 180 deg about
//! the line of sight with a perfect prediction (fts_eval: attitude error p99 179.99 deg, 53/300
//! filter rejections). The same frames matched without a prediction show that the view is
//! ambiguous for an unseeded fit.
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::matcher::Deskew;
use model_matching::{MatchParams, Matcher, Prediction, prepare_library};

#[test]
fn tracking_with_a_correct_prediction_does_not_flip_a_face_on_box() {
    let m = Matcher::new(
        MatchParams::default(),
        prepare_library(&common::library(), &[]).unwrap(),
    )
    .unwrap();
    let mut sim = common::simulator("cooperative_targets.yaml");
    let (mut tracked, mut tracked_flips, mut unseeded_flips, mut worst) = (0, 0, 0, 0.0f64);
    for k in 0..60 {
        let (frame, range, scene) = common::segmented_frame(&mut sim, 0.1 * k as f64);
        if scene.surfaces.is_empty() {
            continue;
        }
        let truth = &frame.truth;
        let r = truth.optical_from_target.rotation;
        let prediction = Prediction {
            model_id: truth.model_id.clone(),
            scanner_from_target: truth.optical_from_target,
            motion: Some(common::truth_motion(truth)),
        };
        let error = |out: &model_matching::MatchOutcome| {
            out.best
                .as_ref()
                .filter(|b| out.matched && b.model_id == truth.model_id)
                .map(|b| b.pose.rotation.angle_to(&r))
        };
        let out = m.match_frame(&scene, Some(&range), Some(&prediction));
        if let Some(e) = error(&out) {
            tracked += 1;
            worst = worst.max(e);
            // Half a turn and more: a flip, not an inaccurate pose.
            tracked_flips += usize::from(e > 1.5);
        }
        let unseeded = m.match_frame(&scene, Some(&range), None);
        unseeded_flips += usize::from(error(&unseeded).is_some_and(|e| e > 1.5));
        // Whether the frame was de-skewed is reported (the node counts it), and why not.
        assert_eq!(out.deskew, Deskew::Applied);
        assert_eq!(unseeded.deskew, Deskew::NoMotion);
        if k == 0 {
            let mut bad = prediction.clone();
            if let Some(mo) = bad.motion.as_mut() {
                mo.velocity_m_s.x = f64::NAN;
            }
            let o = m.match_frame(&scene, Some(&range), Some(&bad));
            assert_eq!(o.deskew, Deskew::MotionNotFinite);
            let untimed = model_matching::scene::RangeFrame {
                row_time_offset_s: Vec::new(),
                column_time_offset_s: Vec::new(),
                ..range.clone()
            };
            let o = m.match_frame(&scene, Some(&untimed), Some(&prediction));
            assert_eq!(o.deskew, Deskew::NoTiming);
            assert_eq!(
                m.match_frame(&scene, None, Some(&prediction)).deskew,
                Deskew::NoTiming
            );
        }
    }
    eprintln!(
        "tracked {tracked}/60, flips tracked {tracked_flips}, unseeded {unseeded_flips}, worst tracked error {:.2} deg",
        worst.to_degrees()
    );
    assert!(tracked >= 55, "only {tracked} of 60 frames tracked");
    assert_eq!(tracked_flips, 0, "tracking flipped {tracked_flips} frames");
    // The failure the test guards against exists on these frames: the unseeded fit flips some.
    assert!(
        unseeded_flips >= 1,
        "no unseeded flip: the frames do not exercise the ambiguity"
    );
}
