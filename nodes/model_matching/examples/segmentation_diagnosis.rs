//! Why identification fails through the segmentation library: renders random views of one model
//! (the `match_eval --source segmented` frames), segments them and prints, for every view the matcher
//! gets wrong, the truth faces (pixels, pixels the segmentation's window can see), the scene surfaces
//! (type, area, pixels, the truth face under most of their pixels and its share), the candidates, and
//! the constraints that prune the truth interpretation (each scene surface assigned to the face under
//! most of its pixels).
//!
//! ```text
//! cargo run --release -p model_matching --example segmentation_diagnosis -- MODEL RANGE_M [TRIALS] [SEED] [all]
//! ```
//! With `REPLAY_MATCH_EVAL=1` the views are those of `match_eval --trials TRIALS --seed SEED`.
#![allow(clippy::unwrap_used)]

use model_matching::evaluation::{face_pixel_counts, random_pose, segment_synthetic_full};
use model_matching::model::ModelFaceKind;
use model_matching::scene::SurfaceKind;
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchParams, Matcher, prepare_library};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model_id = args
        .first()
        .cloned()
        .unwrap_or_else(|| "box_satellite".into());
    let range_m: f64 = args.get(1).map_or(Ok(30.0), |s| s.parse())?;
    let trials: usize = args.get(2).map_or(Ok(20), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let show_all = args.get(4).is_some_and(|s| s == "all");
    let library = fts_models::ModelLibrary::load_dir("config/models")?;
    let matcher = Matcher::new(MatchParams::default(), prepare_library(&library, &[])?)?;
    let model = matcher
        .models()
        .iter()
        .find(|m| m.id == model_id)
        .ok_or_else(|| anyhow::anyhow!("no model {model_id}"))?;
    let alone = Matcher::new(
        MatchParams::default(),
        prepare_library(&library, std::slice::from_ref(&model_id))?,
    )?;
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut n3) = (0, 0);
    // REPLAY_MATCH_EVAL=1: walk the frame sequence of `match_eval --trials TRIALS --seed SEED` (every
    // library model, ranges 10, 30, 100 m, one generator) and diagnose only MODEL at RANGE_M, so the
    // views are exactly those match_eval scored.
    let replay = std::env::var_os("REPLAY_MATCH_EVAL").is_some();
    let sequence: Vec<(usize, f64, usize)> = if replay {
        (0..matcher.models().len())
            .flat_map(|m| {
                [10.0, 30.0, 100.0]
                    .into_iter()
                    .flat_map(move |r| (0..trials).map(move |t| (m, r, t)))
            })
            .collect()
    } else {
        let m = matcher
            .models()
            .iter()
            .position(|m| m.id == model_id)
            .unwrap();
        (0..trials).map(|t| (m, range_m, t)).collect()
    };
    for (m, r, trial) in sequence {
        let truth = random_pose(&mut rng, r, 2.5f64.to_radians());
        let frame = scanner.render(&matcher.models()[m], &truth, &mut rng);
        if matcher.models()[m].id != model_id || r != range_m {
            continue;
        }
        let faces = face_pixel_counts(
            &frame.labels,
            scanner.width,
            scanner.height,
            seg.window_radius_px as usize,
            seg.min_window_points as usize,
        );
        let visible = faces
            .iter()
            .filter(|f| f.2 >= seg.min_surface_pixels as usize)
            .count();
        let Ok(segm) = segment_synthetic_full(&scanner, &frame, &seg) else {
            println!("trial {trial}: segmentation failed");
            continue;
        };
        let map = segm.to_feature_map();
        let scene = model_matching::convert::scene_from_feature_map(&map)?.0;
        let out = matcher.match_frame(&scene, Some(&frame.range), None);
        let id = out
            .best
            .as_ref()
            .filter(|_| out.matched)
            .map(|b| b.model_id.clone());
        let correct = id.as_deref() == Some(model_id.as_str());
        if visible >= 3 {
            n3 += 1;
            ok += usize::from(correct);
        }
        if correct && !show_all {
            continue;
        }
        println!(
            "\n=== trial {trial}: {} visible (opened >= {}), identified {:?} {}",
            visible, seg.min_surface_pixels, id, out.reason
        );
        let name = |fid: u16| {
            model
                .faces
                .iter()
                .find(|f| f.face_id == fid)
                .map_or("?".to_string(), |f| {
                    format!("{} ({:.3} m²)", f.name, f.area_m2)
                })
        };
        for (fid, px, opened) in &faces {
            // Which segmentation stage kept or lost the face's pixels: the local-fit state of each
            // pixel (flat / roof / step) and whether a surface of the label image took it.
            let mut st = [0usize; 4];
            let mut labelled: BTreeMap<u16, usize> = BTreeMap::new();
            for (i, t) in frame.labels.iter().enumerate() {
                if t == fid {
                    let k = match segm.states[i] {
                        segmentation::STATE_FLAT => 0,
                        segmentation::STATE_ROOF => 1,
                        segmentation::STATE_STEP => 2,
                        _ => 3,
                    };
                    st[k] += 1;
                    if segm.labels[i] != 0 {
                        *labelled.entry(segm.labels[i]).or_default() += 1;
                    }
                }
            }
            println!(
                "  truth face {fid:3} {:40} px {px:5} opened {opened:5} | states flat {} roof {} step {} other {} | in surfaces {labelled:?}",
                name(*fid),
                st[0],
                st[1],
                st[2],
                st[3]
            );
        }
        // Dominant truth face per scene surface.
        let mut overlap: BTreeMap<u32, BTreeMap<u16, usize>> = BTreeMap::new();
        for (l, t) in segm.labels.iter().zip(&frame.labels) {
            if *l != 0 {
                *overlap
                    .entry(u32::from(*l))
                    .or_default()
                    .entry(*t)
                    .or_default() += 1;
            }
        }
        let mut assignment = Vec::new();
        for s in &scene.surfaces {
            let o = overlap.get(&s.id).cloned().unwrap_or_default();
            let total: usize = o.values().sum();
            let (dom, n) = o
                .iter()
                .max_by_key(|e| *e.1)
                .map_or((0, 0), |e| (*e.0, *e.1));
            let kind = match &s.kind {
                SurfaceKind::Plane { .. } => "plane".to_string(),
                SurfaceKind::Cylinder { radius_m, .. } => format!("cyl r={radius_m:.3}"),
                SurfaceKind::Sphere { radius_m, .. } => format!("sph r={radius_m:.3}"),
            };
            println!(
                "  scene {:2} {:12} area {:7.3} px {:5} -> face {:3} {} share {:.2} others {:?}",
                s.id,
                kind,
                s.area_m2,
                s.pixel_count,
                dom,
                name(dom),
                n as f64 / total.max(1) as f64,
                o.iter().filter(|e| *e.0 != dom).collect::<Vec<_>>()
            );
            if dom != 0 && n * 2 > total {
                // Oriented face facing the sensor at the truth pose.
                let k = model.faces.iter().position(|f| {
                    f.face_id == dom
                        && match f.kind {
                            ModelFaceKind::Plane { normal, .. } => {
                                (truth.rotation * normal).dot(&s.centroid.coords) < 0.0
                            }
                            _ => true,
                        }
                });
                if let Some(k) = k {
                    assignment.push((s.id, k));
                }
            }
        }
        for c in &out.candidates {
            println!(
                "  candidate {:14} score {:.3} matched {} inliers {:.3} leaves {} nodes {}",
                c.model_id,
                c.score,
                c.matched_surfaces,
                c.inlier_fraction,
                c.interpretations,
                c.tree_nodes
            );
        }
        if let Some(b) = &out.best {
            let err = b.pose.rotation.angle_to(&truth.rotation).to_degrees();
            println!(
                "  best {} att err {:.2} deg (first equivalent) ver {:?}",
                b.model_id,
                err,
                (
                    b.verification.inliers,
                    b.verification.violations,
                    b.verification.missing,
                    b.verification.unexplained,
                    b.verification.occluded
                )
            );
            for c in &b.correspondences {
                println!("    {} -> {}", c.scene_surface_id, c.model_face);
            }
        }
        let own = alone.match_frame(&scene, Some(&frame.range), None);
        if let Some(b) = &own.best {
            let err = model_matching::evaluation::pose_error(&b.equivalent_poses, &truth).0;
            let v = &b.verification;
            println!(
                "  alone: score {:.3} att err {:.2} deg inl {:.3} (in {} viol {} miss {} unexpl {} occl {}) {:?}",
                b.score,
                err.to_degrees(),
                v.inlier_fraction,
                v.inliers,
                v.violations,
                v.missing,
                v.unexplained,
                v.occluded,
                b.correspondences
                    .iter()
                    .map(|c| format!("{}->{}", c.scene_surface_id, c.model_face))
                    .collect::<Vec<_>>()
            );
            let tv = model_matching::verify::verify(
                model,
                &truth,
                &frame.range,
                &model_matching::verify::FrameSamples::new(&frame.range, 1500),
                &model_matching::verify::VerifySettings::from_params(
                    &model_matching::MatchParams::default(),
                ),
            );
            if std::env::var_os("TIME_VERIFY").is_some() {
                let fs = model_matching::verify::FrameSamples::new(&frame.range, 1500);
                for n in [1500usize, 300, 150] {
                    let vs = model_matching::verify::VerifySettings {
                        samples: n,
                        ..model_matching::verify::VerifySettings::from_params(
                            &model_matching::MatchParams::default(),
                        )
                    };
                    let fsn = model_matching::verify::FrameSamples::new(&frame.range, n);
                    let t0 = std::time::Instant::now();
                    for _ in 0..100 {
                        std::hint::black_box(model_matching::verify::verify(
                            model,
                            &b.pose,
                            &frame.range,
                            &fsn,
                            &vs,
                        ));
                    }
                    println!("  verify {n}: {:.3} ms", t0.elapsed().as_secs_f64() * 10.0);
                }
                let _ = fs;
            }
            println!(
                "  truth pose: score {:.3} inl {:.3} (in {} viol {} miss {} unexpl {} occl {})",
                tv.score,
                tv.inlier_fraction,
                tv.inliers,
                tv.violations,
                tv.missing,
                tv.unexplained,
                tv.occluded
            );
        }
        for why in matcher.explain_interpretation(&scene, &model_id, &assignment) {
            println!("  truth interpretation: {why}");
        }
    }
    println!("\n{model_id} at {range_m} m: {ok}/{n3} correct with >= 3 segmentable faces");
    Ok(())
}
