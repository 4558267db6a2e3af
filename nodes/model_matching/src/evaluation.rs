//! Monte-Carlo evaluation of identification and single-frame pose accuracy on simulated frames: random
//! attitudes (uniform over SO(3), so ±180° about every axis) and ranges, every library model as the
//! target, a confusion matrix and pose errors against truth. Used by the small test and the
//! `match_eval` command. The frame source is a closure, so the same harness runs on the synthetic
//! renderer of this crate or on the scanner simulator + segmentation pipeline.

use crate::matcher::{Matcher, Prediction};
use crate::scene::{RangeFrame, Scene};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::collections::BTreeMap;

/// One simulated frame, as the matcher sees it, plus what the evaluation needs to know.
#[derive(Debug, Clone)]
pub struct EvalFrame {
    /// Feature map.
    pub scene: Scene,
    /// Range frame for verification.
    pub range: Option<RangeFrame>,
    /// Number of visible model faces by the truth labels ([`Visibility`], the same for every source).
    pub visible_faces: usize,
    /// Fraction of the model's pixels hidden by occluders (0 for unoccluded views).
    pub occluded_fraction: f64,
}

/// A random `scanner_from_target`: uniform attitude, the target centre at `range_m` along a direction
/// within `max_bearing_rad` of the optical axis.
pub fn random_pose<R: Rng>(rng: &mut R, range_m: f64, max_bearing_rad: f64) -> Isometry3<f64> {
    // Uniform rotation (Shoemake).
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let q = nalgebra::Quaternion::new(
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        u1.sqrt() * (tau * u3).sin(),
        u1.sqrt() * (tau * u3).cos(),
    );
    let az = rng.random_range(-max_bearing_rad..=max_bearing_rad);
    let el = rng.random_range(-max_bearing_rad..=max_bearing_rad);
    let d = Vector3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos());
    Isometry3::from_parts(
        Translation3::from(d * range_m),
        UnitQuaternion::from_quaternion(q),
    )
}

/// Pose error of an estimate against truth, minimised over the model's symmetry.
pub fn pose_error(estimate_equivalents: &[Isometry3<f64>], truth: &Isometry3<f64>) -> (f64, f64) {
    estimate_equivalents
        .iter()
        .map(|e| {
            (
                e.rotation.angle_to(&truth.rotation),
                (e.translation.vector - truth.translation.vector).norm(),
            )
        })
        .fold((f64::INFINITY, f64::INFINITY), |a, b| {
            if b.0 < a.0 { b } else { a }
        })
}

/// One trial's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// True model.
    pub truth_model: String,
    /// Identified model (`None` = no match).
    pub identified: Option<String>,
    /// Range [m].
    pub range_m: f64,
    /// Visible faces.
    pub visible_faces: usize,
    /// Attitude error [rad] (when identified correctly).
    pub attitude_error_rad: Option<f64>,
    /// Position error [m] (when identified correctly).
    pub position_error_m: Option<f64>,
    /// Reported 1-sigma attitude (sqrt of the largest rotation variance) [rad].
    pub attitude_sigma_rad: Option<f64>,
    /// Processing time [s] (wall clock, informative only).
    pub processing_time_s: f64,
    /// The no-match reason (empty when matched).
    pub reason: String,
    /// Candidate scores: (model, score, interpretations, tree nodes).
    pub candidates: Vec<(String, f64, usize, usize)>,
    /// The true `scanner_from_target`.
    pub truth_pose: Isometry3<f64>,
    /// The best candidate's pose (when anything matched).
    pub estimate: Option<Isometry3<f64>>,
}

/// Summary of a set of trials.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// `confusion[truth][identified or "none"]`.
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Trials with at least 3 visible faces: (correct, total).
    pub correct_3faces: (usize, usize),
    /// All trials: (correct, total).
    pub correct_all: (usize, usize),
}

/// Run `trials` for the target `truth_model`, rendering frames with `frame_of(pose, rng)`.
#[allow(clippy::too_many_arguments)]
pub fn run_trials<R: Rng>(
    matcher: &Matcher,
    truth_model: &str,
    ranges_m: &[f64],
    trials_per_range: usize,
    max_bearing_rad: f64,
    rng: &mut R,
    mut frame_of: impl FnMut(&Isometry3<f64>, &mut R) -> EvalFrame,
) -> Vec<Trial> {
    let mut out = Vec::new();
    let equivalents = |id: &str, p: &Isometry3<f64>| {
        matcher
            .models()
            .iter()
            .find(|m| m.id == id)
            .map(|m| m.equivalent_poses(p))
            .unwrap_or_else(|| vec![*p])
    };
    for &range_m in ranges_m {
        for _ in 0..trials_per_range {
            let truth = random_pose(rng, range_m, max_bearing_rad);
            let frame = frame_of(&truth, rng);
            let t0 = std::time::Instant::now();
            let outcome =
                matcher.match_frame(&frame.scene, frame.range.as_ref(), None::<&Prediction>);
            let dt = t0.elapsed().as_secs_f64();
            let identified = outcome
                .matched
                .then(|| outcome.best.as_ref().map(|b| b.model_id.clone()))
                .flatten();
            let (mut att, mut pos, mut sig) = (None, None, None);
            if let (Some(id), Some(b)) = (&identified, &outcome.best)
                && id == truth_model
            {
                let (a, p) = pose_error(&equivalents(id, &b.pose), &truth);
                att = Some(a);
                pos = Some(p);
                let rot = b.covariance.fixed_view::<3, 3>(3, 3).symmetric_eigen();
                sig = Some(rot.eigenvalues.max().max(0.0).sqrt());
            }
            out.push(Trial {
                truth_model: truth_model.to_string(),
                identified,
                range_m,
                visible_faces: frame.visible_faces,
                attitude_error_rad: att,
                position_error_m: pos,
                attitude_sigma_rad: sig,
                processing_time_s: dt,
                reason: outcome.reason.clone(),
                candidates: outcome
                    .candidates
                    .iter()
                    .map(|c| (c.model_id.clone(), c.score, c.interpretations, c.tree_nodes))
                    .collect(),
                truth_pose: truth,
                estimate: outcome.best.as_ref().map(|b| b.pose),
            });
        }
    }
    out
}

/// Confusion matrix and rates of a set of trials.
pub fn summarise(trials: &[Trial]) -> Summary {
    let mut s = Summary::default();
    for t in trials {
        let got = t.identified.clone().unwrap_or_else(|| "none".into());
        *s.confusion
            .entry(t.truth_model.clone())
            .or_default()
            .entry(got.clone())
            .or_default() += 1;
        let ok = got == t.truth_model;
        s.correct_all.1 += 1;
        s.correct_all.0 += usize::from(ok);
        if t.visible_faces >= 3 {
            s.correct_3faces.1 += 1;
            s.correct_3faces.0 += usize::from(ok);
        }
    }
    s
}

/// The synthetic frame source of this crate (ideal segmentation of a ray-cast frame).
pub fn synthetic_source<'a, R: Rng>(
    scanner: &'a crate::synthetic::SyntheticScanner,
    model: &'a crate::model::MatchModel,
) -> impl FnMut(&Isometry3<f64>, &mut R) -> EvalFrame + 'a {
    move |pose, rng| {
        let frame = scanner.render(model, pose, rng);
        let map = scanner.feature_map(model, pose, &frame, rng);
        let visible_faces = visible_faces(
            &frame.labels,
            scanner.width,
            scanner.height,
            &Visibility::default(),
        );
        let scene = crate::convert::scene_from_feature_map(&map)
            .map(|s| s.0)
            .unwrap_or_default();
        EvalFrame {
            scene,
            range: Some(frame.range),
            visible_faces,
            occluded_fraction: 0.0,
        }
    }
}

/// Segment a synthetic frame with the segmentation library (range sigma from the scanner's noise
/// model, uniform reflectance, no platform motion).
///
/// # Errors
/// The segmentation library's error, as text.
pub fn segment_synthetic(
    scanner: &crate::synthetic::SyntheticScanner,
    frame: &crate::synthetic::SyntheticFrame,
    params: &segmentation::SegmentationParams,
) -> Result<fts_msgs::msg::FeatureMap, String> {
    segment_synthetic_full(scanner, frame, params).map(|s| s.to_feature_map())
}

/// [`segment_synthetic`], returning the whole segmentation (label image, surfaces, edges).
///
/// # Errors
/// The segmentation library's error, as text.
pub fn segment_synthetic_full(
    scanner: &crate::synthetic::SyntheticScanner,
    frame: &crate::synthetic::SyntheticFrame,
    params: &segmentation::SegmentationParams,
) -> Result<segmentation::Segmentation, String> {
    let r = &frame.range;
    let sigma: Vec<f32> = r
        .range_m
        .iter()
        .map(|x| {
            if x.is_finite() {
                (scanner.range_sigma_m + scanner.range_sigma_per_m * f64::from(*x)) as f32
            } else {
                f32::NAN
            }
        })
        .collect();
    let refl: Vec<f32> = r
        .range_m
        .iter()
        .map(|x| if x.is_finite() { 0.5 } else { 0.0 })
        .collect();
    let seg_frame = segmentation::RangeFrame::new(
        r.width,
        r.height,
        r.range_m.clone(),
        sigma,
        refl,
        r.column_azimuth_rad.clone(),
        r.row_elevation_rad.clone(),
        vec![UnitQuaternion::identity(); r.height],
        segmentation::Stamp::default(),
        "scanner_optical_frame".into(),
    )
    .map_err(|e| e.to_string())?;
    segmentation::segment(&seg_frame, params).map_err(|e| e.to_string())
}

/// When a model face counts as visible in a truth label image (the "≥ 3 visible faces" condition of
/// the identification target): at least `min_pixels` of its pixels lie in a `(2h+1)²` window whose
/// returns all come from that face and number at least `min_window_points` (see
/// [`face_pixel_counts`]). The same criterion judges every frame source (ideal segmentation,
/// segmentation library, scanner simulator); it depends on the truth labels only, never on what a
/// segmentation made of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Visibility {
    /// Half size of the window [px].
    pub window_radius_px: usize,
    /// Fewest returns of the face in a window.
    pub min_window_points: usize,
    /// Fewest segmentable pixels of a visible face.
    pub min_pixels: usize,
}

impl Default for Visibility {
    /// The segmentation library's defaults: 5×5 local fit windows of at least 9 returns, surfaces of at
    /// least 30 pixels.
    fn default() -> Self {
        let p = segmentation::SegmentationParams::default();
        Self {
            window_radius_px: p.window_radius_px as usize,
            min_window_points: p.min_window_points as usize,
            min_pixels: p.min_surface_pixels as usize,
        }
    }
}

/// Distinct model faces visible in a truth label image (`width × height`, 0 = no return) by the
/// criterion `v`.
pub fn visible_faces(labels: &[u16], width: usize, height: usize, v: &Visibility) -> usize {
    face_pixel_counts(
        labels,
        width,
        height,
        v.window_radius_px,
        v.min_window_points,
    )
    .iter()
    .filter(|f| f.2 >= v.min_pixels)
    .count()
}

/// Pixels of each model face (truth labels, 0 = no return) that lie in at least one `(2h+1)²` window
/// (`h = window_radius_px`) whose returns all come from that face and number at least
/// `min_window_points`: the pixels where a windowed local surface fit (the segmentation's first step,
/// which needs `min_window_points` returns and sees another face in its window as a crease or step)
/// can see the face's interior. A face region thinner than the window (seen edge-on, or a few pixels
/// across at long range) has none, whatever its pixel count; returns of the background do not spoil a
/// window (there are none in space). Returns `(face_id, pixels, segmentable pixels)`.
pub fn face_pixel_counts(
    labels: &[u16],
    width: usize,
    height: usize,
    window_radius_px: usize,
    min_window_points: usize,
) -> Vec<(u16, usize, usize)> {
    let h = window_radius_px;
    let mut counts: BTreeMap<u16, (usize, usize)> = BTreeMap::new();
    for l in labels.iter().filter(|l| **l != 0) {
        counts.entry(*l).or_default().0 += 1;
    }
    if labels.len() != width * height {
        return counts.into_iter().map(|(k, v)| (k, v.0, 0)).collect();
    }
    // Window centres whose returns are all one face, then every pixel of that face in such a window.
    let mut covered = vec![false; labels.len()];
    for r in 0..height {
        for c in 0..width {
            let l = labels[r * width + c];
            if l == 0 {
                continue;
            }
            let rows = r.saturating_sub(h)..=(r + h).min(height - 1);
            let cols = c.saturating_sub(h)..=(c + h).min(width - 1);
            let mut n = 0;
            let mut uniform = true;
            for rr in rows.clone() {
                for cc in cols.clone() {
                    match labels[rr * width + cc] {
                        0 => {}
                        x if x == l => n += 1,
                        _ => uniform = false,
                    }
                }
            }
            if uniform && n >= min_window_points {
                for rr in rows.clone() {
                    for cc in cols.clone() {
                        if labels[rr * width + cc] == l {
                            covered[rr * width + cc] = true;
                        }
                    }
                }
            }
        }
    }
    for (i, l) in labels.iter().enumerate() {
        if covered[i] {
            counts.entry(*l).or_default().1 += 1;
        }
    }
    counts.into_iter().map(|(k, v)| (k, v.0, v.1)).collect()
}

/// Frame source: synthetic render of `truth_model` -> segmentation library -> FeatureMap -> Scene.
pub fn segmented_source<'a, R: Rng>(
    scanner: &'a crate::synthetic::SyntheticScanner,
    truth_model: &'a crate::model::MatchModel,
    params: &'a segmentation::SegmentationParams,
) -> impl FnMut(&Isometry3<f64>, &mut R) -> EvalFrame + 'a {
    move |pose, rng| {
        let frame = scanner.render(truth_model, pose, rng);
        let scene = segment_synthetic(scanner, &frame, params)
            .ok()
            .and_then(|map| crate::convert::scene_from_feature_map(&map).ok())
            .map(|s| s.0)
            .unwrap_or_default();
        EvalFrame {
            scene,
            range: Some(frame.range.clone()),
            visible_faces: visible_faces(
                &frame.labels,
                scanner.width,
                scanner.height,
                &Visibility::default(),
            ),
            occluded_fraction: 0.0,
        }
    }
}
