//! The strut views at 10 m that acquisition gets more than 10° wrong (the seeded views of
//! `tests/free_rotation.rs`): for each, the chosen pose's score against the truth's, the axis and
//! position errors, the matched faces, and the verification score over ±45° of roll about the true
//! axis at the true position. Run from the repository root:
//! `cargo run --release -p model_matching --example strut_roll_probe`.
//!
//! Finding (2026-12-16): the truth scores 1.000 and every roll within ±45° of it at the true position
//! ≥ 0.95, the chosen poses 0.83–0.94: the verification prefers the truth; the search does not reach
//! it. The failures match only tube sides and are slid 0.14–1.08 m along the axis, so the axial
//! position is as free as the roll. Starts along a free slide (0.15 m apart over the model's extent)
//! made it worse (7 instead of 3 of 141 views): they crowd the 48 screened hypotheses. Sliding each
//! screened hypothesis to its best quick score instead left 3 of 141 (other views) and more 2–5°
//! errors. Neither was kept; what is left to try is a joint slide-and-roll search on the full
//! verification for the few hypotheses that match tube sides only.
#![allow(clippy::unwrap_used)]
use model_matching::evaluation::{pose_error, random_pose, segmented_source};
use model_matching::synthetic::SyntheticScanner;
use model_matching::verify::{FrameSamples, VerifySettings, verify};
use model_matching::{MatchParams, Matcher, prepare_library};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let lib = fts_models::ModelLibrary::load_dir("config/models").unwrap();
    let p = MatchParams::default();
    let m = Matcher::new(
        p.clone(),
        prepare_library(&lib, &["truss_strut".to_string()]).unwrap(),
    )
    .unwrap();
    let strut = &m.models()[0];
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let vs = VerifySettings::from_params(&p);
    for seed in 1..=4u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut src = segmented_source(&scanner, strut, &seg);
        for _ in 0..40 {
            let truth = random_pose(&mut rng, 10.0, 2.5f64.to_radians());
            let f = src(&truth, &mut rng);
            let out = m.match_frame(&f.scene, f.range.as_ref(), None);
            let Some(b) = out.best.as_ref().filter(|_| out.matched) else {
                continue;
            };
            let (a, _) = pose_error(&b.equivalent_poses, &truth);
            if f.visible_faces < 3 || a < 10f64.to_radians() {
                continue;
            }
            let fr = f.range.as_ref().unwrap();
            let samples = FrameSamples::new(fr, vs.samples);
            let axis = truth.rotation * nalgebra::Vector3::z_axis();
            let mut line = String::new();
            for k in -9..=9 {
                let q =
                    nalgebra::UnitQuaternion::from_axis_angle(&axis, (k as f64 * 5.0).to_radians());
                let pose = nalgebra::Isometry3::from_parts(truth.translation, q * truth.rotation);
                line += &format!(
                    " {:+}:{:.3}",
                    k * 5,
                    verify(strut, &pose, fr, &samples, &vs).score
                );
            }
            let rot = b.covariance.fixed_view::<3, 3>(3, 3).into_owned();
            let roll_sigma = (axis.dot(&(rot * axis.into_inner()))).sqrt().to_degrees();
            let est_axis = b.pose.rotation * nalgebra::Vector3::z_axis();
            let axis_err = est_axis.dot(&axis).abs().min(1.0).acos().to_degrees();
            let pos_err = (b.pose.translation.vector - truth.translation.vector).norm();
            println!(
                "  axis error {axis_err:.2} deg, position error {pos_err:.3} m, matched {:?}",
                b.correspondences
                    .iter()
                    .map(|c| c.model_face.clone())
                    .collect::<Vec<_>>()
            );
            println!(
                "seed {seed}: error {:.1} deg, score {:.3} (truth {:.3}), roll sigma {:.2} deg, surfaces {}, roll scan:{line}",
                a.to_degrees(),
                b.score,
                verify(strut, &truth, fr, &samples, &vs).score,
                roll_sigma,
                f.scene.surfaces.len()
            );
        }
    }
}
