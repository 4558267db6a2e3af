//! Why the learnt model reports 180-degree flips: renders random views of the hand-built default
//! satellite, segments them, matches with the learnt model standing in for the hand-built one and, for
//! every flipped pose, verifies the truth pose and the returned pose with both models.
//!
//! ```text
//! cargo run --release -p model_matching --example learnt_flips -- LEARNT.yaml RANGE_M [TRIALS] [SEED]
//! ```
#![allow(clippy::unwrap_used)]

use model_matching::evaluation::{random_pose, segment_synthetic};
use model_matching::model::ModelFaceKind;
use model_matching::scene::SurfaceKind;
use model_matching::synthetic::SyntheticScanner;
use model_matching::verify::{FrameSamples, VerifySettings, verify};
use model_matching::{MatchModel, MatchParams, Matcher};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .cloned()
        .unwrap_or_else(|| "/tmp/box_learnt.yaml".into());
    let range_m: f64 = args.get(1).map_or(Ok(30.0), |s| s.parse())?;
    let trials: usize = args.get(2).map_or(Ok(20), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let library = fts_models::ModelLibrary::load_dir("config/models")?;
    let hand = MatchModel::new(library.get("box_satellite").unwrap())?;
    let mut lm = fts_models::ObjectModel::from_yaml_file(&path)?;
    lm.id = "box_satellite".into();
    let learnt = MatchModel::new(&lm)?;
    let mut p = MatchParams::default();
    // Experiments: MM_HYP, MM_SCREEN, MM_VERIFY, MM_NODES override the search caps.
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<usize>().ok());
    if let Some(v) = env("MM_HYP") {
        p.max_hypotheses_per_model = v;
    }
    if let Some(v) = env("MM_SCREEN") {
        p.screened_hypotheses_per_model = v;
    }
    if let Some(v) = env("MM_VERIFY") {
        p.verified_hypotheses_per_model = v;
    }
    if let Some(v) = env("MM_NODES") {
        p.max_tree_nodes_per_model = v;
    }
    let matcher = Matcher::new(p.clone(), vec![MatchModel::new(&lm)?])?;
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let vs = VerifySettings::from_params(&p);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut flips, mut n) = (0, 0);
    for trial in 0..trials {
        let truth = random_pose(&mut rng, range_m, 2.5f64.to_radians());
        let frame = scanner.render(&hand, &truth, &mut rng);
        let map = segment_synthetic(&scanner, &frame, &seg).map_err(anyhow::Error::msg)?;
        let scene = model_matching::convert::scene_from_feature_map(&map)?.0;
        let out = matcher.match_frame(&scene, Some(&frame.range), None);
        let Some(b) = out.best.as_ref().filter(|_| out.matched) else {
            continue;
        };
        n += 1;
        let err = b.pose.rotation.angle_to(&truth.rotation).to_degrees();
        if err < 90.0 {
            continue;
        }
        flips += 1;
        let d = truth.rotation.inverse() * b.pose.rotation;
        let samples = FrameSamples::new(&frame.range, p.verification_samples);
        println!(
            "trial {trial}: flip {err:.1} deg about body {:?}, {} surfaces",
            d.axis().map(|a| a.into_inner()),
            scene.surfaces.len()
        );
        for (name, m) in [("learnt", &learnt), ("hand", &hand)] {
            for (which, pose) in [("truth", &truth), ("estimate", &b.pose)] {
                let v = verify(m, pose, &frame.range, &samples, &vs);
                println!(
                    "  {name:6} at {which:8}: score {:.3} inlier_fraction {:.3} inliers {} violations {} missing {} unexplained {} occluded {}",
                    v.score,
                    v.inlier_fraction,
                    v.inliers,
                    v.violations,
                    v.missing,
                    v.unexplained,
                    v.occluded
                );
            }
        }
        println!(
            "  candidates {:?}",
            out.candidates
                .iter()
                .map(|c| (c.interpretations, c.tree_nodes))
                .collect::<Vec<_>>()
        );
        // The truth interpretation: each of the largest scene surfaces on the learnt face it lies on at
        // the truth pose, and what prunes it.
        let mut surf: Vec<_> = scene
            .surfaces
            .iter()
            .filter(|s| s.pixel_count >= p.min_surface_pixels)
            .collect();
        surf.sort_by(|a, b| b.area_m2.total_cmp(&a.area_m2));
        surf.truncate(p.max_scene_surfaces);
        let mut assignment = Vec::new();
        for s in &surf {
            let local = truth.inverse() * s.centroid;
            let n_local = truth.rotation.inverse() * s.normal;
            let best = learnt
                .faces
                .iter()
                .enumerate()
                .filter_map(|(k, f)| match &f.kind {
                    ModelFaceKind::Plane { normal, offset_m }
                        if matches!(s.kind, SurfaceKind::Plane { .. }) =>
                    {
                        let a = n_local.angle(normal);
                        let d = (normal.dot(&local.coords) - offset_m).abs();
                        let near = (local - f.centroid).norm();
                        (a < 0.2 && d < 0.1).then_some((k, a + d + 0.1 * near))
                    }
                    ModelFaceKind::Cylinder {
                        axis,
                        center,
                        radius_m,
                        ..
                    } if matches!(s.kind, SurfaceKind::Cylinder { .. }) => {
                        let w = local - center;
                        let dr = ((w - axis * axis.dot(&w)).norm() - radius_m).abs();
                        (dr < 0.15).then_some((k, dr))
                    }
                    _ => None,
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            println!(
                "  scene {} (body: n [{:.3}, {:.3}, {:.3}] c [{:.2}, {:.2}, {:.2}], sigma n {:.4} d {:.4}, rms {:.4}) {:?} area {:.3} px {}: truth face {:?}",
                s.id,
                n_local.x,
                n_local.y,
                n_local.z,
                local.x,
                local.y,
                local.z,
                s.normal_sigma_rad,
                s.offset_sigma_m,
                s.fit_rms_m,
                match s.kind {
                    SurfaceKind::Plane { .. } => "plane",
                    SurfaceKind::Cylinder { .. } => "cylinder",
                    SurfaceKind::Sphere { .. } => "sphere",
                },
                s.area_m2,
                s.pixel_count,
                best.map(|b| &learnt.faces[b.0].name)
            );
            if let Some((k, _)) = best {
                assignment.push((s.id, k));
            }
        }
        let why = matcher.explain_interpretation(&scene, "box_satellite", &assignment);
        println!("  truth interpretation pruned by: {why:?}");
        // The largest consistent part of it (greedy, largest surfaces first).
        let mut greedy: Vec<(u32, usize)> = Vec::new();
        for a in &assignment {
            let mut t = greedy.clone();
            t.push(*a);
            if matcher
                .explain_interpretation(&scene, "box_satellite", &t)
                .is_empty()
            {
                greedy = t;
            }
        }
        println!("  consistent part of the truth interpretation: {greedy:?}");
        for (k, f) in learnt.faces.iter().enumerate() {
            if let ModelFaceKind::Plane { normal, offset_m } = &f.kind {
                println!(
                    "    face {k} {}: n [{:.2}, {:.2}, {:.2}] d {:.2} area {:.3} coplanar {:.3}",
                    f.name, normal.x, normal.y, normal.z, offset_m, f.area_m2, f.coplanar_area_m2
                );
            }
        }
        for c in &b.correspondences {
            println!("  corr scene {} -> {}", c.scene_surface_id, c.model_face);
        }
    }
    println!("{flips} flips of {n} matched");
    Ok(())
}
