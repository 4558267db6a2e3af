//! `match_eval`: Monte-Carlo identification and single-frame pose accuracy on simulated frames
//! (random attitudes over all of SO(3), i.e. ±180° about every axis; target centre within ±2.5° of the
//! boresight; every library model as the target), with the confusion matrix.
//!
//! ```text
//! match_eval [--trials 25] [--ranges 10,30,100] [--source segmented|ideal] [--seed 1]
//!            [--models config/models] [--learnt PATH.yaml --replaces box_satellite]
//! ```
//! `MATCH_EVAL_VERBOSE=1` also lists every miss of a view with ≥ 3 visible faces and every attitude
//! error above `MATCH_EVAL_ERROR_DEG` (default 90, the flips) with its axis in the body frame.
//!
//! `--source segmented` (default) runs the segmentation library on each rendered frame; `ideal` uses
//! this crate's ideal segmentation. With `--learnt`, the learnt model replaces `--replaces` in the
//! matcher's library while frames are still rendered from the hand-built model.

use anyhow::{Context, bail};
use model_matching::evaluation::{
    Trial, run_trials, segmented_source, summarise, synthetic_source,
};
use model_matching::synthetic::SyntheticScanner;
use model_matching::{MatchModel, MatchParams, Matcher};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let mut trials = 25usize;
    let mut ranges = vec![10.0, 30.0, 100.0];
    let mut source = "segmented".to_string();
    let mut seed = 1u64;
    let mut models_dir = "config/models".to_string();
    let mut learnt: Option<String> = None;
    let mut replaces = "box_satellite".to_string();
    let mut scenario: Option<String> = None;
    let mut frames = 60usize;
    let mut frame_dt_s = 1.0f64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--trials" => trials = val()?.parse()?,
            "--ranges" => {
                ranges = val()?
                    .split(',')
                    .map(|s| s.trim().parse())
                    .collect::<Result<_, _>>()?
            }
            "--source" => source = val()?,
            "--seed" => seed = val()?.parse()?,
            "--models" => models_dir = val()?,
            "--learnt" => learnt = Some(val()?),
            "--replaces" => replaces = val()?,
            "--scenario" => scenario = Some(val()?),
            "--frames" => frames = val()?.parse()?,
            "--frame-dt" => frame_dt_s = val()?.parse()?,
            "-h" | "--help" => {
                println!(
                    "match_eval [--trials N] [--ranges a,b,c] [--source segmented|ideal] [--seed S] [--models DIR] [--learnt FILE --replaces ID]"
                );
                return Ok(());
            }
            other => bail!("unknown argument `{other}`"),
        }
    }
    if source == "scanner" {
        let path = scenario.context("--source scanner needs --scenario FILE")?;
        return scanner_eval(&path, &models_dir, frames, frame_dt_s);
    }
    if source != "segmented" && source != "ideal" {
        bail!("--source must be `segmented`, `ideal` or `scanner`");
    }
    let library = fts_models::ModelLibrary::load_dir(&models_dir)?;
    let truth_models: Vec<MatchModel> = library
        .models
        .iter()
        .map(MatchModel::new)
        .collect::<Result<_, _>>()?;
    let mut matcher_models: Vec<MatchModel> = truth_models
        .iter()
        .filter(|m| learnt.is_none() || m.id != replaces)
        .map(|m| library.get(&m.id).map(MatchModel::new).context("model"))
        .collect::<anyhow::Result<Result<_, _>>>()??;
    if let Some(path) = &learnt {
        let mut m = fts_models::ObjectModel::from_yaml_file(path)?;
        println!(
            "learnt model `{}` ({} faces) stands in for `{replaces}`",
            m.id,
            m.faces.len()
        );
        // The learnt model stands for the hand-built one: same id, so identification and pose errors
        // are scored against the hand-built truth.
        m.id = replaces.clone();
        matcher_models.push(MatchModel::new(&m)?);
    }
    let matcher = Matcher::new(MatchParams::default(), matcher_models)?;
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut all: Vec<Trial> = Vec::new();
    for truth in &truth_models {
        if learnt.is_some() && truth.id != replaces {
            continue;
        }
        let t = if source == "segmented" {
            run_trials(
                &matcher,
                &truth.id,
                &ranges,
                trials,
                2.5f64.to_radians(),
                &mut rng,
                segmented_source(&scanner, truth, &seg),
            )
        } else {
            run_trials(
                &matcher,
                &truth.id,
                &ranges,
                trials,
                2.5f64.to_radians(),
                &mut rng,
                synthetic_source(&scanner, truth),
            )
        };
        all.extend(t);
    }
    println!("# match_eval: source {source}, {trials} trials per model and range, seed {seed}");
    println!(
        "scanner: {}x{} px, {:.0}x{:.0} deg, range sigma {} m + {} x range",
        scanner.width,
        scanner.height,
        scanner.fov_az_rad.to_degrees(),
        scanner.fov_el_rad.to_degrees(),
        scanner.range_sigma_m,
        scanner.range_sigma_per_m
    );
    let s = summarise(&all);
    println!("\n## Confusion matrix (rows: truth, columns: identified)");
    let mut cols: Vec<String> = s
        .confusion
        .values()
        .flat_map(|r| r.keys().cloned())
        .collect();
    cols.sort();
    cols.dedup();
    println!("| truth | {} |", cols.join(" | "));
    println!("|---|{}", "---|".repeat(cols.len()));
    for (truth, row) in &s.confusion {
        let cells: Vec<String> = cols
            .iter()
            .map(|c| row.get(c).copied().unwrap_or(0).to_string())
            .collect();
        println!("| {truth} | {} |", cells.join(" | "));
    }
    let three: Vec<&Trial> = all.iter().filter(|t| t.visible_faces >= 3).collect();
    for (label, set) in [
        ("all views", all.iter().collect::<Vec<_>>()),
        (">= 3 visible faces", three),
    ] {
        let ok = set
            .iter()
            .filter(|t| t.identified.as_deref() == Some(t.truth_model.as_str()))
            .count();
        let wrong = set
            .iter()
            .filter(|t| {
                t.identified.is_some() && t.identified.as_deref() != Some(t.truth_model.as_str())
            })
            .count();
        println!(
            "\nidentification, {label}: {ok}/{} correct ({:.1}%), {wrong} wrong, {} no match",
            set.len(),
            100.0 * ok as f64 / set.len().max(1) as f64,
            set.len() - ok - wrong
        );
    }
    for truth in &truth_models {
        let set: Vec<&Trial> = all
            .iter()
            .filter(|t| t.truth_model == truth.id && t.visible_faces >= 3)
            .collect();
        if set.is_empty() {
            continue;
        }
        let ok = set
            .iter()
            .filter(|t| t.identified.as_deref() == Some(t.truth_model.as_str()))
            .count();
        println!(
            "  {}: {ok}/{} correct with >= 3 visible faces ({:.1}%)",
            truth.id,
            set.len(),
            100.0 * ok as f64 / set.len() as f64
        );
    }
    if std::env::var_os("MATCH_EVAL_VERBOSE").is_some() {
        for t in all.iter().filter(|t| {
            t.visible_faces >= 3 && t.identified.as_deref() != Some(t.truth_model.as_str())
        }) {
            println!(
                "miss: {} at {} m, {} faces: {} {:?}",
                t.truth_model, t.range_m, t.visible_faces, t.reason, t.candidates
            );
        }
        // Flips (errors above MATCH_EVAL_ERROR_DEG, default 90): the rotation between truth and
        // estimate, in the body frame.
        let threshold_rad = std::env::var("MATCH_EVAL_ERROR_DEG")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(90.0)
            .to_radians();
        for t in all
            .iter()
            .filter(|t| t.attitude_error_rad.is_some_and(|a| a > threshold_rad))
        {
            if let Some(e) = &t.estimate {
                let d = t.truth_pose.rotation.inverse() * e.rotation;
                let axis = d.axis().map(|a| a.into_inner()).unwrap_or_default();
                println!(
                    "error: {} at {} m, {} faces, {:.1} deg modulo symmetry (largest 1-sigma {:.1} deg); {:.1} deg about body [{:.3}, {:.3}, {:.3}], position error {:.3} m, candidates {:?}",
                    t.truth_model,
                    t.range_m,
                    t.visible_faces,
                    t.attitude_error_rad.unwrap_or(f64::NAN).to_degrees(),
                    t.attitude_sigma_rad.unwrap_or(f64::NAN).to_degrees(),
                    d.angle().to_degrees(),
                    axis.x,
                    axis.y,
                    axis.z,
                    (e.translation.vector - t.truth_pose.translation.vector).norm(),
                    t.candidates
                );
            }
        }
    }
    println!("\n## Single-frame pose error of correct identifications (>= 3 visible faces)");
    println!(
        "| model | range m | n | attitude median deg | attitude p95 deg | attitude max deg | flips > 90 deg | position median % | position p95 % | reported 1-sigma median deg | time median ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for truth in &truth_models {
        for &r in &ranges {
            let rows: Vec<&Trial> = all
                .iter()
                .filter(|t| {
                    t.truth_model == truth.id
                        && t.range_m == r
                        && t.visible_faces >= 3
                        && t.attitude_error_rad.is_some()
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            let mut att: Vec<f64> = rows
                .iter()
                .filter_map(|t| t.attitude_error_rad)
                .map(f64::to_degrees)
                .collect();
            let mut pos: Vec<f64> = rows
                .iter()
                .filter_map(|t| t.position_error_m)
                .map(|p| 100.0 * p / r)
                .collect();
            let mut sig: Vec<f64> = rows
                .iter()
                .filter_map(|t| t.attitude_sigma_rad)
                .map(f64::to_degrees)
                .collect();
            let mut time: Vec<f64> = rows.iter().map(|t| t.processing_time_s * 1e3).collect();
            let flips = att.iter().filter(|a| **a > 90.0).count();
            println!(
                "| {} | {r} | {} | {:.3} | {:.3} | {:.3} | {flips} | {:.3} | {:.3} | {:.3} | {:.1} |",
                truth.id,
                rows.len(),
                percentile(&mut att, 0.5),
                percentile(&mut att, 0.95),
                percentile(&mut att, 1.0),
                percentile(&mut pos, 0.5),
                percentile(&mut pos, 0.95),
                percentile(&mut sig, 0.5),
                percentile(&mut time, 0.5)
            );
        }
    }
    Ok(())
}

/// Frames of a scenario from the scanner simulator (AMCW physics, reflectance gating, platform
/// motion) -> segmentation library -> matcher, scored against the simulator's truth.
fn scanner_eval(path: &str, models_dir: &str, frames: usize, dt: f64) -> anyhow::Result<()> {
    let library = fts_models::ModelLibrary::load_dir(models_dir)?;
    let models: Vec<MatchModel> = library
        .models
        .iter()
        .map(MatchModel::new)
        .collect::<Result<_, _>>()?;
    let matcher = Matcher::new(MatchParams::default(), models)?;
    let scenario = scanner_driver::scenario::Scenario::load(path)?;
    let mut sim =
        scanner_driver::Simulator::new(scanner_driver::ScannerParams::default(), scenario)?;
    let fp = scanner_driver::params::FrameParams::default();
    let seg = segmentation::SegmentationParams::default();
    println!("# match_eval --source scanner: {path}, {frames} frames every {dt} s");
    println!(
        "| t s | range m | faces | identified | score | attitude err deg | position err m | 1-sigma att deg | ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let (mut ok, mut n3, mut ok3) = (0, 0, 0);
    let mut att_all = Vec::new();
    for k in 0..frames {
        let t = k as f64 * dt;
        let frame = sim.generate(t);
        let stamp = fts_msgs::builtin_interfaces::Time {
            sec: t.floor() as i32,
            nanosec: ((t - t.floor()) * 1e9) as u32,
        };
        let m = scanner_driver::messages::frame_messages(&frame, stamp, &fp, false);
        let seg_frame = segmentation::RangeFrame::from_messages(
            &m.range,
            &m.range_sigma,
            &m.reflectance,
            &m.scan_info,
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        // A frame without any return (target beyond range) segments to nothing: an empty feature map.
        let map = segmentation::segment(&seg_frame, &seg)
            .map(|s| s.to_feature_map())
            .unwrap_or_default();
        let (scene, _) = model_matching::convert::scene_from_feature_map(&map)?;
        let range = model_matching::convert::range_frame_from_msgs(&m.range, &m.scan_info)?;
        let truth = &frame.truth;
        let faces = model_matching::evaluation::visible_faces(
            &frame.labels,
            m.range.width as usize,
            m.range.height as usize,
            &model_matching::evaluation::Visibility::default(),
        );
        let t0 = std::time::Instant::now();
        let out = matcher.match_frame(&scene, Some(&range), None);
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let id = out
            .best
            .as_ref()
            .filter(|_| out.matched)
            .map(|b| b.model_id.clone());
        let correct = id.as_deref() == Some(truth.model_id.as_str());
        ok += usize::from(correct);
        if faces >= 3 {
            n3 += 1;
            ok3 += usize::from(correct);
        }
        let (mut ae, mut pe, mut sg, mut sc) = (f64::NAN, f64::NAN, f64::NAN, 0.0);
        if let (true, Some(b)) = (correct, &out.best) {
            let (a, p) = model_matching::evaluation::pose_error(
                &b.equivalent_poses,
                &truth.optical_from_target,
            );
            ae = a.to_degrees();
            pe = p;
            sc = b.score;
            sg = b
                .covariance
                .fixed_view::<3, 3>(3, 3)
                .symmetric_eigen()
                .eigenvalues
                .max()
                .max(0.0)
                .sqrt()
                .to_degrees();
            att_all.push(ae);
        }
        println!(
            "| {t:.1} | {:.1} | {faces} | {} | {sc:.3} | {ae:.3} | {pe:.4} | {sg:.3} | {ms:.1} |",
            truth.optical_from_target.translation.vector.norm(),
            id.unwrap_or_else(|| format!("none ({})", out.reason))
        );
    }
    att_all.sort_by(f64::total_cmp);
    println!(
        "\ncorrect: {ok}/{frames}; with >= 3 visible faces {ok3}/{n3}; attitude error median {:.3} deg, p95 {:.3} deg",
        percentile(&mut att_all.clone(), 0.5),
        percentile(&mut att_all, 0.95)
    );
    Ok(())
}
