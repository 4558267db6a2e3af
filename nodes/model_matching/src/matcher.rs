//! Identification and pose: hypothesise-and-test matching of the scene surfaces against every library
//! model (VISTA phase 3, section 4 of the paper), by an interpretation tree.
//!
//! * Levels of the tree are the scene surfaces, largest first; a branch assigns an oriented model face
//!   or the wildcard (surface of something else, or badly segmented).
//! * **Unary** pruning: surface type, visible area at most `area_tolerance_factor` × the face area
//!   (with its touching coplanar neighbours, which a segmentation may merge), cylinder and sphere
//!   radii. Beyond the model's own faces, a scene cylinder may be a *rounded convex edge* of two
//!   narrow planar faces ([`crate::model::MatchModel::new`]), and a scene plane a *strip* of a long
//!   tube (what a segmentation makes of a tube a few pixels across). In **tracking** mode the
//!   predicted pose adds gates on the normal angle and the plane distance, so the tree collapses to a
//!   handful of branches.
//! * **Binary** pruning against every earlier assignment: angle between normals (axes), the signed
//!   distance of one centroid to the other plane against the model's range for that face pair, the
//!   largest centroid distance, roof-edge convexity (a scene roof edge contradicts a model edge of the
//!   other convexity; faces without a common model edge may look joined in the image), and one face
//!   seen as two coplanar pieces only if they are coplanar (strips of one tube: only near enough).
//! * Each complete interpretation with at least `min_matched_surfaces` surfaces gets a pose
//!   ([`crate::fit`]: the three-point construction then least squares), is ranked at feature level,
//!   the best `screened_hypotheses_per_model` are screened by a quick verification on
//!   `screening_samples` pixels (feature ranks tie whenever several interpretations explain the same
//!   surfaces), and the best few of those are verified against the range points ([`crate::verify`])
//!   and refined on them. Hypotheses that differ by a model symmetry are one hypothesis, reported
//!   with every equivalent pose.
//! * Every model gets a score; the best is the identification, the second the runner-up. No match
//!   comes with a reason.

use crate::deskew::{TargetMotion, deskew_scene, residual_covariance, unknown_motion_covariance};
use crate::fit::{FitSigmas, Pairing, fit_pose};
use crate::model::{MatchModel, ModelFaceKind, angle, folded_angle};
use crate::params::MatchParams;
use crate::scene::{EdgeType, RangeFrame, Scene, SceneSurface, SurfaceKind};
use crate::verify::{FrameSamples, Verification, VerifySettings, refine_on_points, verify};
use fts_models::Convexity;
use nalgebra::{Isometry3, Matrix6, Point3};

/// Search mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Exhaustive over the library.
    Acquisition,
    /// Seeded by a predicted pose of a known model.
    Tracking,
}

impl Mode {
    /// The `ModelMatch.mode` string.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Acquisition => "acquisition",
            Mode::Tracking => "tracking",
        }
    }
}

/// A pose prediction (from pose_kalman) for tracking.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Model being tracked.
    pub model_id: String,
    /// Predicted `scanner_from_target` at the feature map's stamp.
    pub scanner_from_target: Isometry3<f64>,
    /// The target's predicted motion relative to the scanner, when known (as pose_kalman estimates
    /// it; the matcher adds the scanner's own turn during the scan from the frame's row corrections,
    /// [`TargetMotion::relative_to_reference`]): the range points and the feature map are then
    /// de-skewed to the stamp ([`crate::deskew`]) before matching, and only the motion's uncertainty
    /// enters the covariance.
    pub motion: Option<TargetMotion>,
}

/// Whether a frame was de-skewed, and why not (counted by the node in `/diagnostics`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Deskew {
    /// The feature map and the range points were moved to the stamp with the predicted motion.
    Applied,
    /// No motion to de-skew with (acquisition, or a prediction without a measured twist).
    NoMotion,
    /// The prediction's motion had a non-finite component: ignored.
    MotionNotFinite,
    /// No range frame, or one without pixel times (`ScanInfo.row/column_time_offset_s`).
    NoTiming,
}

impl Deskew {
    /// Name for diagnostics keys.
    pub fn as_str(self) -> &'static str {
        match self {
            Deskew::Applied => "applied",
            Deskew::NoMotion => "no_motion",
            Deskew::MotionNotFinite => "motion_not_finite",
            Deskew::NoTiming => "no_timing",
        }
    }
}

/// One scene-surface to model-face correspondence of a result.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceMatch {
    /// Scene surface id.
    pub scene_surface_id: u32,
    /// Model face name.
    pub model_face: String,
    /// Model face id.
    pub face_id: u16,
    /// RMS residual [m].
    pub residual_m: f64,
}

/// The best hypothesis of one model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelHypothesis {
    /// Model id.
    pub model_id: String,
    /// Score in [0, 1].
    pub score: f64,
    /// `scanner_from_target`.
    pub pose: Isometry3<f64>,
    /// 6×6 covariance over (x, y, z, rot x, rot y, rot z) in the scanner frame.
    pub covariance: Matrix6<f64>,
    /// Every pose equivalent under the model's symmetry (first = `pose`).
    pub equivalent_poses: Vec<Isometry3<f64>>,
    /// Correspondences.
    pub correspondences: Vec<SurfaceMatch>,
    /// Named feature points in the scanner frame.
    pub feature_points: Vec<(String, Point3<f64>)>,
    /// Verification (default when no range frame was given).
    pub verification: Verification,
    /// Whether it was verified against range points.
    pub verified: bool,
}

/// Score summary of one candidate model.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateResult {
    /// Model id.
    pub model_id: String,
    /// Score in [0, 1] (0 when no consistent interpretation).
    pub score: f64,
    /// Scene surfaces matched.
    pub matched_surfaces: usize,
    /// Inlier fraction of the range points.
    pub inlier_fraction: f64,
    /// Interpretations evaluated.
    pub interpretations: usize,
    /// Tree nodes expanded.
    pub tree_nodes: usize,
}

/// Result of matching one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchOutcome {
    /// Whether the frame was identified.
    pub matched: bool,
    /// Why not, when not matched (empty otherwise).
    pub reason: String,
    /// Mode actually used.
    pub mode: Mode,
    /// The identification (also present below the threshold, for diagnostics, when `matched` is false).
    pub best: Option<ModelHypothesis>,
    /// Runner-up model id and score.
    pub runner_up: Option<(String, f64)>,
    /// Every candidate model, best first.
    pub candidates: Vec<CandidateResult>,
    /// Whether the frame was de-skewed before matching.
    pub deskew: Deskew,
}

struct Ctx<'a> {
    scene: &'a Scene,
    surfaces: Vec<&'a SceneSurface>,
    model: &'a MatchModel,
    params: &'a MatchParams,
    candidates: Vec<Vec<usize>>,
    nodes: usize,
    leaves: Vec<Vec<Option<usize>>>,
    best_count: usize,
}

fn surface_direction(s: &SceneSurface) -> Option<(nalgebra::Vector3<f64>, bool)> {
    match &s.kind {
        SurfaceKind::Plane { normal, .. } => Some((*normal, false)),
        SurfaceKind::Cylinder { axis, .. } => Some((*axis, true)),
        SurfaceKind::Sphere { .. } => None,
    }
}

/// A long cylinder (length at least this many radii) may be seen as planar strips: a segmentation
/// of a tube a few pixels across fits its flanks with narrow planes.
pub const STRIP_MIN_ASPECT: f64 = 10.0;

/// Whether scene surface `s` is a planar strip of model face `f` (a long cylinder).
fn is_strip(s: &SceneSurface, f: &crate::model::ModelFace) -> bool {
    matches!(
        (&s.kind, &f.kind),
        (SurfaceKind::Plane { .. }, ModelFaceKind::Cylinder { radius_m, length_m, .. })
            if f.parts.len() == 1 && *length_m >= STRIP_MIN_ASPECT * radius_m
    )
}

fn unary_ok(s: &SceneSurface, f: &crate::model::ModelFace, p: &MatchParams) -> bool {
    // Visible area at most the face's (with its coplanar neighbours, which a segmentation may merge
    // into one surface) plus spill-over at the boundary; partial views and split faces are smaller.
    let area_ok = s.area_m2 <= f.coplanar_area_m2 * p.area_tolerance_factor + 0.02;
    match (&s.kind, &f.kind) {
        (SurfaceKind::Plane { .. }, ModelFaceKind::Plane { .. }) => area_ok,
        (
            SurfaceKind::Cylinder { radius_m: rs, .. },
            ModelFaceKind::Cylinder { radius_m: rm, .. },
        )
        | (SurfaceKind::Sphere { radius_m: rs, .. }, ModelFaceKind::Sphere { radius_m: rm, .. }) => {
            area_ok && (rs - rm).abs() <= p.radius_tolerance_factor * rm + 0.02
        }
        (
            SurfaceKind::Plane { .. },
            ModelFaceKind::Cylinder {
                radius_m, length_m, ..
            },
        ) => {
            // A strip is narrower than the visible half of the tube.
            is_strip(s, f)
                && s.area_m2 <= 2.0 * radius_m * length_m * p.area_tolerance_factor + 0.02
        }
        _ => false,
    }
}

fn tracking_ok(
    s: &SceneSurface,
    f: &crate::model::ModelFace,
    pose: &Isometry3<f64>,
    p: &MatchParams,
) -> bool {
    match (&s.kind, &f.kind) {
        (
            SurfaceKind::Plane { normal, .. },
            ModelFaceKind::Plane {
                normal: nm,
                offset_m,
            },
        ) => {
            let n = pose.rotation * nm;
            let d = offset_m + n.dot(&pose.translation.vector);
            // The centroid must also lie on the face at the prediction, not anywhere in its plane:
            // coplanar faces (the two solar arrays of a box seen face-on) pass the normal and distance
            // gates for each other, and a swapped pair pulls the fit 180 deg about their normal.
            let in_face = (pose.inverse() * s.centroid - f.centroid).norm()
                <= 2.0 * f.radius_of_gyration_m + p.tracking_distance_gate_m;
            angle(normal, &n) <= p.tracking_angle_gate_rad
                && (n.dot(&s.centroid.coords) - d).abs() <= p.tracking_distance_gate_m
                && in_face
        }
        (
            SurfaceKind::Cylinder { axis, point, .. },
            ModelFaceKind::Cylinder {
                axis: am, center, ..
            },
        ) => {
            let a = pose.rotation * am;
            let c = pose * center;
            let d = point - c;
            folded_angle(axis, &a) <= p.tracking_angle_gate_rad
                && (d - a * a.dot(&d)).norm() <= p.tracking_distance_gate_m
        }
        (SurfaceKind::Sphere { center: cs, .. }, ModelFaceKind::Sphere { center, .. }) => {
            (cs - pose * center).norm() <= p.tracking_distance_gate_m
        }
        _ => false,
    }
}

impl Ctx<'_> {
    fn binary_ok(&self, i: usize, a: usize, j: usize, b: usize) -> bool {
        self.binary_check(i, a, j, b).is_none()
    }

    /// The first binary constraint that scene surfaces `i`, `j` assigned to oriented faces `a`, `b`
    /// violate (`None`: consistent).
    fn binary_check(&self, i: usize, a: usize, j: usize, b: usize) -> Option<&'static str> {
        let (si, sj) = (self.surfaces[i], self.surfaces[j]);
        let (fa, fb) = (&self.model.faces[a], &self.model.faces[b]);
        let p = self.params;
        let ang_tol = |extra: f64| p.normal_angle_tolerance_rad + 3.0 * extra;
        let sig = si.normal_sigma_rad + sj.normal_sigma_rad;
        if fa.parts.len() > 1 || fb.parts.len() > 1 {
            if fa.parts.iter().any(|x| fb.parts.contains(x)) {
                return Some("a rounded edge and one of its faces");
            }
        } else if fa.face_id == fb.face_id {
            if a != b {
                return Some("both sides of one plate");
            }
            if let ModelFaceKind::Cylinder { .. } = fa.kind {
                // Strips (or pieces) of one tube: creases between them are facets of the fit.
                let ok = (si.centroid - sj.centroid).norm()
                    <= self.model.pair(a, b).max_distance_m + p.distance_tolerance_m;
                return (!ok).then_some("pieces of one cylinder too far apart");
            }
            // One face seen in two pieces: coplanar pieces, not joined by a roof edge.
            if self.scene.roof_edge(si.id, sj.id).is_some() {
                return Some("one face in two pieces joined by a roof edge");
            }
            let ok = match (&si.kind, &sj.kind) {
                (
                    SurfaceKind::Plane { normal: ni, .. },
                    SurfaceKind::Plane {
                        normal: nj,
                        offset_m: dj,
                    },
                ) => {
                    angle(ni, nj) <= ang_tol(sig)
                        && (nj.dot(&si.centroid.coords) - dj).abs() <= p.distance_tolerance_m
                }
                _ => {
                    (si.centroid - sj.centroid).norm()
                        <= self.model.pair(a, b).max_distance_m + p.distance_tolerance_m
                }
            };
            return (!ok).then_some("one face in two pieces that are not coplanar");
        }
        let pair = self.model.pair(a, b);
        let (strip_i, strip_j) = (is_strip(si, fa), is_strip(sj, fb));
        if strip_i || strip_j {
            // A strip's normal is perpendicular to its tube's axis: against a direction at the model
            // angle beta from that axis, the cosine is at most sin(beta).
            if !(strip_i && strip_j)
                && let (Some((di, _)), Some((dj, _))) =
                    (surface_direction(si), surface_direction(sj))
                && pair.angle_rad.is_finite()
                && di.dot(&dj).abs() > pair.angle_rad.sin() + ang_tol(sig).sin()
            {
                return Some("strip normal against the tube axis");
            }
        } else if let (Some((di, ci)), Some((dj, cj))) =
            (surface_direction(si), surface_direction(sj))
        {
            let measured = if ci || cj {
                folded_angle(&di, &dj)
            } else {
                angle(&di, &dj)
            };
            if pair.angle_rad.is_finite() && (measured - pair.angle_rad).abs() > ang_tol(sig) {
                return Some("angle between normals/axes");
            }
        }
        let tol_d = p.distance_tolerance_m;
        if let SurfaceKind::Plane { normal, offset_m } = &sj.kind {
            let d = normal.dot(&si.centroid.coords) - offset_m;
            let [lo, hi] = pair.distance_to_plane_m;
            if lo.is_finite() && (d < lo - tol_d || d > hi + tol_d) {
                return Some("distance of the first centroid to the second plane");
            }
        }
        if let SurfaceKind::Plane { normal, offset_m } = &si.kind {
            let d = normal.dot(&sj.centroid.coords) - offset_m;
            let [lo, hi] = self.model.pair(b, a).distance_to_plane_m;
            if lo.is_finite() && (d < lo - tol_d || d > hi + tol_d) {
                return Some("distance of the second centroid to the first plane");
            }
        }
        if (si.centroid - sj.centroid).norm() > pair.max_distance_m + tol_d {
            return Some("centroid distance");
        }
        if p.use_edge_constraints
            && let Some(t) = self.scene.roof_edge(si.id, sj.id)
        {
            let want = match t {
                EdgeType::ConvexRoof => Convexity::Convex,
                _ => Convexity::Concave,
            };
            // A model edge of the other convexity contradicts the scene; faces without a common model
            // edge may still look joined (a face merged with a coplanar neighbour, a plate next to a
            // body face in the image), so they are left to the geometric tests.
            if pair.edge.is_some_and(|e| e != want) {
                return Some("roof edge convexity");
            }
        }
        None
    }

    fn search(&mut self, level: usize, assign: &mut Vec<Option<usize>>, matched: usize) {
        if self.nodes >= self.params.max_tree_nodes_per_model
            || self.leaves.len() >= self.params.max_hypotheses_per_model
        {
            return;
        }
        self.nodes += 1;
        let remaining = self.surfaces.len() - level;
        let need = self
            .params
            .min_matched_surfaces
            .max(self.best_count.saturating_sub(1));
        if matched + remaining < need {
            return;
        }
        if level == self.surfaces.len() {
            self.best_count = self.best_count.max(matched);
            self.leaves.push(assign.clone());
            return;
        }
        for k in 0..self.candidates[level].len() {
            let a = self.candidates[level][k];
            let ok = (0..level).all(|j| assign[j].is_none_or(|b| self.binary_ok(level, a, j, b)));
            if ok {
                assign.push(Some(a));
                self.search(level + 1, assign, matched + 1);
                assign.pop();
            }
        }
        assign.push(None);
        self.search(level + 1, assign, matched);
        assign.pop();
    }
}

/// Hypotheses per model refined on the range points after the first verification pass.
const REFINED_HYPOTHESES_PER_MODEL: usize = 3;

struct Scored {
    pairings: Vec<Pairing>,
    fit: crate::fit::PoseFit,
    feature_score: f64,
}

/// A rotation of the feature fit with a 1σ above this \[rad\] is taken as free: the matched surfaces
/// do not determine it (a strut whose end fittings were not segmented: the tube and its strips fix
/// the axis, not the roll about it; the weak centroid priors of unmatched surfaces are all that
/// bound it).
const FREE_ROTATION_SIGMA_RAD: f64 = 0.2;

/// Acquisition hypotheses whose feature fit leaves a rotation free are expanded into
/// `free_rotation_starts` starts about that axis (16, 22.5° apart: the worst start is 11.25° from
/// the truth, inside the point fit's ±45° basins on the strut's square fittings) (through the body origin), each right after its
/// source, for the verification on the range points to choose from: from the one start the fit
/// gave, the point refinement settles wherever the range points are flat in that rotation (the
/// strut at 10 m came out 24–45° off about its axis in 4 of 39 views with 0.4–0.8° reported,
/// the curvature of a wrong basin). A start that is a symmetric copy of a hypothesis kept before
/// it is dropped (as in the tree's scoring). Only the hypotheses that get screened are expanded.
fn with_free_rotation_starts(
    scored: Vec<Scored>,
    model: &MatchModel,
    p: &MatchParams,
) -> Vec<Scored> {
    let mut out: Vec<Scored> = Vec::with_capacity(scored.len());
    for (k, s) in scored.into_iter().enumerate() {
        let axis = (k < p.screened_hypotheses_per_model)
            .then(|| free_rotation_axis(&s.fit.covariance))
            .flatten();
        let starts: Vec<Scored> = axis.map_or_else(Vec::new, |a| {
            (1..p.free_rotation_starts)
                .map(|i| {
                    let turn = nalgebra::UnitQuaternion::from_axis_angle(
                        &a,
                        i as f64 * std::f64::consts::TAU / p.free_rotation_starts as f64,
                    );
                    Scored {
                        pairings: s.pairings.clone(),
                        fit: crate::fit::PoseFit {
                            pose: Isometry3::from_parts(
                                s.fit.pose.translation,
                                turn * s.fit.pose.rotation,
                            ),
                            ..s.fit.clone()
                        },
                        feature_score: s.feature_score,
                    }
                })
                .collect()
        });
        // The tree's hypotheses are distinct already; only the new starts are checked.
        out.push(s);
        for e in starts {
            if !out
                .iter()
                .any(|o| same_pose(model, &o.fit.pose, &e.fit.pose, p))
            {
                out.push(e);
            }
        }
    }
    out
}

/// The axis (scanner frame) of the least determined rotation of a pose covariance, when its 1σ is
/// above [`FREE_ROTATION_SIGMA_RAD`].
fn free_rotation_axis(covariance: &Matrix6<f64>) -> Option<nalgebra::Unit<nalgebra::Vector3<f64>>> {
    let rot: nalgebra::Matrix3<f64> = covariance.fixed_view::<3, 3>(3, 3).into_owned();
    if !rot.iter().all(|x| x.is_finite()) {
        return None;
    }
    let eig = nalgebra::SymmetricEigen::new(rot);
    let i = eig.eigenvalues.imax();
    (eig.eigenvalues[i] > FREE_ROTATION_SIGMA_RAD * FREE_ROTATION_SIGMA_RAD)
        .then(|| nalgebra::Unit::new_normalize(eig.eigenvectors.column(i).into_owned()))
}

/// The matcher: a prepared model library and parameters.
#[derive(Debug)]
pub struct Matcher {
    params: MatchParams,
    models: Vec<MatchModel>,
}

impl Matcher {
    /// A matcher over prepared models.
    ///
    /// # Errors
    /// Invalid parameters or an empty library.
    pub fn new(params: MatchParams, models: Vec<MatchModel>) -> Result<Self, crate::MatchError> {
        params.validate()?;
        if models.is_empty() {
            return Err(crate::MatchError::EmptyLibrary);
        }
        Ok(Self { params, models })
    }

    /// Parameters.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// Library models.
    pub fn models(&self) -> &[MatchModel] {
        &self.models
    }

    /// Diagnostics: the unary and binary constraints that the interpretation `assignment` (scene
    /// surface id, index into the model's oriented faces) of model `model_id` violates, as text (empty:
    /// the tree accepts it). Used to find out why a known-correct interpretation is pruned.
    pub fn explain_interpretation(
        &self,
        scene: &Scene,
        model_id: &str,
        assignment: &[(u32, usize)],
    ) -> Vec<String> {
        let Some(model) = self.models.iter().find(|m| m.id == model_id) else {
            return vec![format!("no model `{model_id}`")];
        };
        let mut out = Vec::new();
        let mut surfaces = Vec::new();
        let mut faces = Vec::new();
        for &(id, face) in assignment {
            let Some(s) = scene.surfaces.iter().find(|s| s.id == id) else {
                out.push(format!("no scene surface {id}"));
                continue;
            };
            let Some(f) = model.faces.get(face) else {
                out.push(format!("no oriented face {face}"));
                continue;
            };
            if !unary_ok(s, f, &self.params) {
                out.push(format!(
                    "unary: surface {id} ({:.3} m²) vs face {} ({:.3} m²)",
                    s.area_m2, f.name, f.area_m2
                ));
            }
            surfaces.push(s);
            faces.push(face);
        }
        let ctx = Ctx {
            scene,
            surfaces,
            model,
            params: &self.params,
            candidates: Vec::new(),
            nodes: 0,
            leaves: Vec::new(),
            best_count: 0,
        };
        for i in 0..faces.len() {
            for j in 0..i {
                if let Some(why) = ctx.binary_check(i, faces[i], j, faces[j]) {
                    out.push(format!(
                        "binary: surfaces {} / {} as {} / {}: {why}",
                        ctx.surfaces[i].id,
                        ctx.surfaces[j].id,
                        model.faces[faces[i]].name,
                        model.faces[faces[j]].name
                    ));
                }
            }
        }
        out
    }

    /// Match one frame. With a fresh `prediction` of a library model the search is seeded (tracking);
    /// otherwise, or when the seeded search fails and fallback is enabled, exhaustive (acquisition).
    ///
    /// With the prediction's motion known and a range frame with pixel times, the feature map and the
    /// range points are first moved to the stamp ([`crate::deskew`]) and the covariance includes the
    /// pose error the motion's uncertainty leaves ([`crate::deskew::residual_covariance`]); without
    /// it, the scan-motion error of a target moving at up to `acquisition_max_relative_speed_m_s`.
    pub fn match_frame(
        &self,
        scene: &Scene,
        range: Option<&RangeFrame>,
        prediction: Option<&Prediction>,
    ) -> MatchOutcome {
        let (motion, deskew) = match (prediction.and_then(|p| p.motion), range) {
            (None, _) => (None, Deskew::NoMotion),
            (Some(m), _) if !m.is_finite() => (None, Deskew::MotionNotFinite),
            (Some(m), Some(f)) => match f.scanner_rotation_rate_rad_s() {
                Some(w) => (Some(m.relative_to_reference(&w)), Deskew::Applied),
                None => (None, Deskew::NoTiming),
            },
            (Some(_), None) => (None, Deskew::NoTiming),
        };
        let deskewed = match (motion, range) {
            (Some(m), Some(f)) => Some((
                deskew_scene(scene, f, &m),
                RangeFrame {
                    deskew: Some(m),
                    ..f.clone()
                },
            )),
            _ => None,
        };
        let (scene, range) = match &deskewed {
            Some((s, f)) => (s, Some(f)),
            None => (scene, range),
        };
        let motion_covariance = motion.map_or_else(
            || unknown_motion_covariance(self.params.acquisition_max_relative_speed_m_s),
            |m| m.covariance,
        );
        if let Some(pred) = prediction
            && let Some(m) = self.models.iter().find(|m| m.id == pred.model_id)
        {
            let out = self.run(
                scene,
                range,
                &[m],
                Some(&pred.scanner_from_target),
                Mode::Tracking,
                &motion_covariance,
            );
            if out.matched || !self.params.tracking_fallback_to_acquisition {
                return MatchOutcome { deskew, ..out };
            }
        }
        let all: Vec<&MatchModel> = self.models.iter().collect();
        let out = self.run(
            scene,
            range,
            &all,
            None,
            Mode::Acquisition,
            &motion_covariance,
        );
        MatchOutcome { deskew, ..out }
    }

    fn run(
        &self,
        scene: &Scene,
        range: Option<&RangeFrame>,
        models: &[&MatchModel],
        seed: Option<&Isometry3<f64>>,
        mode: Mode,
        motion_covariance: &Matrix6<f64>,
    ) -> MatchOutcome {
        let p = &self.params;
        let no = |reason: String,
                  candidates: Vec<CandidateResult>,
                  best: Option<ModelHypothesis>| MatchOutcome {
            matched: false,
            reason,
            mode,
            best,
            runner_up: None,
            candidates,
            deskew: Deskew::NoMotion,
        };
        if scene.surfaces.is_empty() {
            return no("feature map has no surfaces".into(), Vec::new(), None);
        }
        let mut surfaces: Vec<&SceneSurface> = scene
            .surfaces
            .iter()
            .filter(|s| s.pixel_count >= p.min_surface_pixels)
            .collect();
        if surfaces.is_empty() {
            return no(
                format!(
                    "no surface has at least min_surface_pixels = {} pixels",
                    p.min_surface_pixels
                ),
                Vec::new(),
                None,
            );
        }
        surfaces.sort_by(|a, b| b.area_m2.total_cmp(&a.area_m2).then(a.id.cmp(&b.id)));
        surfaces.truncate(p.max_scene_surfaces);
        let total_area: f64 = surfaces.iter().map(|s| s.area_m2).sum();
        let owned: Vec<SceneSurface> = surfaces.iter().map(|s| (*s).clone()).collect();
        let returns = range
            .map(|f| FrameSamples::new(f, p.verification_samples))
            .unwrap_or_default();
        let vs = VerifySettings::from_params(p);
        let quick_returns = range
            .map(|f| FrameSamples::new(f, p.screening_samples))
            .unwrap_or_default();
        let qs = VerifySettings {
            samples: p.screening_samples,
            ..vs
        };
        let sigmas = FitSigmas {
            min_normal_sigma_rad: p.min_normal_sigma_rad,
            min_offset_sigma_m: p.min_offset_sigma_m,
            min_triangle_angle_rad: p.min_triangle_angle_rad,
        };
        let mut results: Vec<(CandidateResult, Option<ModelHypothesis>)> = Vec::new();
        for model in models {
            let candidates: Vec<Vec<usize>> = surfaces
                .iter()
                .map(|s| {
                    (0..model.faces.len())
                        .filter(|&k| unary_ok(s, &model.faces[k], p))
                        .filter(|&k| {
                            seed.is_none_or(|pose| tracking_ok(s, &model.faces[k], pose, p))
                        })
                        .collect()
                })
                .collect();
            let mut ctx = Ctx {
                scene,
                surfaces: surfaces.clone(),
                model,
                params: p,
                candidates,
                nodes: 0,
                leaves: Vec::new(),
                best_count: 0,
            };
            ctx.search(0, &mut Vec::new(), 0);
            let (nodes, leaves) = (ctx.nodes, ctx.leaves);
            // Pose and feature-level ranking of each interpretation.
            let mut scored: Vec<Scored> = Vec::new();
            for leaf in &leaves {
                let pairings: Vec<Pairing> = leaf
                    .iter()
                    .enumerate()
                    .filter_map(|(i, f)| f.map(|face| Pairing { scene: i, face }))
                    .collect();
                // Tracking starts the fit at the prediction: surfaces whose normals are all nearly
                // parallel (a box seen face-on with its arrays and docking port) leave the rotation
                // about them free, and the three-point construction then lands on either side of it
                // (cooperative_targets: 1 frame in 6 turned 180 deg about the line of sight with a
                // perfect prediction).
                let fit_from = |start: Option<Isometry3<f64>>| {
                    fit_pose(
                        &owned,
                        model,
                        &pairings,
                        &sigmas,
                        p.refinement_iterations,
                        start,
                    )
                };
                let fit = match seed {
                    Some(s) => fit_from(Some(*s)).or_else(|| fit_from(None)),
                    None => fit_from(None),
                };
                let Some(fit) =
                    fit.filter(|f| seed.is_none_or(|s| near_prediction(model, s, &f.pose, p)))
                else {
                    continue;
                };
                // Hidden faces cannot be seen: a matched face must face the sensor at the fitted pose.
                let facing = pairings.iter().all(|pr| match model.faces[pr.face].kind {
                    ModelFaceKind::Plane { normal, .. } => {
                        let n = fit.pose.rotation * normal;
                        n.dot(&owned[pr.scene].centroid.coords) < 0.0
                    }
                    _ => true,
                });
                if !facing {
                    continue;
                }
                // Area of the scene explained at this pose: matched surfaces, and wildcard surfaces that
                // lie on some model face anyway (a pose that explains more of the scene ranks higher).
                let area: f64 = (0..owned.len())
                    .filter(|&i| {
                        pairings.iter().any(|pr| pr.scene == i)
                            || explained(&owned[i], model, &fit.pose, p)
                    })
                    .map(|i| owned[i].area_m2)
                    .sum();
                let reduced = fit.chi2 / fit.dof as f64;
                let feature_score = (area / total_area.max(1e-12))
                    * (1.0 / (1.0 + 0.02 * (reduced - 1.0).max(0.0)));
                // Deduplicate symmetric copies.
                let dup = scored
                    .iter_mut()
                    .find(|o| same_pose(model, &o.fit.pose, &fit.pose, p));
                match dup {
                    Some(o) if o.feature_score >= feature_score => {}
                    Some(o) => {
                        *o = Scored {
                            pairings,
                            fit,
                            feature_score,
                        }
                    }
                    None => scored.push(Scored {
                        pairings,
                        fit,
                        feature_score,
                    }),
                }
            }
            scored.sort_by(|a, b| b.feature_score.total_cmp(&a.feature_score));
            if seed.is_none() {
                scored = with_free_rotation_starts(scored, model, p);
            }
            let mut best: Option<ModelHypothesis> = None;
            // Stage 1: verify the top hypotheses as fitted; stage 2: refine the best few on the points.
            let mut order: Vec<usize> = (0..scored.len()).collect();
            if let Some(frame) = range {
                // Stage 0: quick screening of the best-ranked hypotheses on a sparse sample.
                order.truncate(p.screened_hypotheses_per_model);
                let quick: Vec<f64> = order
                    .iter()
                    .map(|&i| verify(model, &scored[i].fit.pose, frame, &quick_returns, &qs).score)
                    .collect();
                // `order` is 0..n here, so `quick` is indexed by hypothesis.
                order.sort_by(|a, b| quick[*b].total_cmp(&quick[*a]).then(a.cmp(b)));
            }
            order.truncate(p.verified_hypotheses_per_model);
            if let Some(frame) = range {
                let mut pre: Vec<(usize, f64)> = order
                    .iter()
                    .map(|&i| {
                        (
                            i,
                            verify(model, &scored[i].fit.pose, frame, &returns, &vs).score,
                        )
                    })
                    .collect();
                pre.sort_by(|a, b| b.1.total_cmp(&a.1));
                order = pre.into_iter().map(|e| e.0).collect();
                // Tracking: the gates leave one pose family; refine only the best.
                order.truncate(if seed.is_some() {
                    1
                } else {
                    REFINED_HYPOTHESES_PER_MODEL
                });
            }
            for s in order.iter().map(|&i| &scored[i]) {
                let mut pose = s.fit.pose;
                let mut cov = s.fit.covariance;
                let (ver, verified) = match range {
                    Some(frame) => {
                        let mut v = verify(model, &pose, frame, &returns, &vs);
                        if p.refine_with_range_points {
                            for _ in 0..3 {
                                let Some((refined, c)) = refine_on_points(model, &pose, &v, 3)
                                else {
                                    break;
                                };
                                let v2 = verify(model, &refined, frame, &returns, &vs);
                                // Accept unless the refinement loses support (it minimises the residuals of
                                // the current inliers, so a small score change is resampling noise).
                                if v2.score + 0.02 >= v.score {
                                    let moved = refined.rotation.angle_to(&pose.rotation)
                                        + (refined.translation.vector - pose.translation.vector)
                                            .norm();
                                    pose = refined;
                                    // N_eff = N / k independent samples: the information scales by 1/k.
                                    cov = c * p.point_fit_correlation_samples;
                                    v = v2;
                                    if moved < 1e-6 {
                                        break;
                                    }
                                } else {
                                    break;
                                }
                            }
                        }
                        (v, true)
                    }
                    None => (Verification::default(), false),
                };
                // The point refinement must not carry a tracked pose out of the gate either.
                if seed.is_some_and(|sd| !near_prediction(model, sd, &pose, p)) {
                    continue;
                }
                let score = if verified { ver.score } else { s.feature_score };
                if best.as_ref().is_some_and(|b| b.score >= score) {
                    continue;
                }
                let correspondences = s
                    .pairings
                    .iter()
                    .map(|pr| {
                        let f = &model.faces[pr.face];
                        let residual_m = ver
                            .face_residuals
                            .iter()
                            .find(|e| e.0 == f.face_id)
                            .map(|e| e.2)
                            .unwrap_or_else(|| plane_residual(&owned[pr.scene], f, &pose));
                        SurfaceMatch {
                            scene_surface_id: owned[pr.scene].id,
                            model_face: f.name.clone(),
                            face_id: f.face_id,
                            residual_m,
                        }
                    })
                    .collect();
                best = Some(ModelHypothesis {
                    model_id: model.id.clone(),
                    score,
                    pose,
                    covariance: honest_covariance(&cov, &pose, p)
                        + range.map_or_else(Matrix6::zeros, |f| {
                            residual_covariance(&pose, f, motion_covariance)
                        }),
                    equivalent_poses: model.equivalent_poses(&pose),
                    correspondences,
                    feature_points: model
                        .feature_points
                        .iter()
                        .map(|(n, q)| (n.clone(), pose * q))
                        .collect(),
                    verification: ver,
                    verified,
                });
            }
            let cand = CandidateResult {
                model_id: model.id.clone(),
                score: best.as_ref().map_or(0.0, |b| b.score),
                matched_surfaces: best.as_ref().map_or(0, |b| b.correspondences.len()),
                inlier_fraction: best
                    .as_ref()
                    .map_or(0.0, |b| b.verification.inlier_fraction),
                interpretations: leaves.len(),
                tree_nodes: nodes,
            };
            results.push((cand, best));
        }
        results.sort_by(|a, b| {
            b.0.score
                .total_cmp(&a.0.score)
                .then(a.0.model_id.cmp(&b.0.model_id))
        });
        let candidates: Vec<CandidateResult> = results.iter().map(|r| r.0.clone()).collect();
        let runner_up = candidates.get(1).map(|c| (c.model_id.clone(), c.score));
        let mut it = results.into_iter();
        let Some((top, best)) = it.next() else {
            return no("model library is empty".into(), candidates, None);
        };
        let Some(best) = best else {
            return no(
                format!(
                    "no consistent interpretation of {} scene surfaces with at least {} matched in any model",
                    surfaces.len(),
                    p.min_matched_surfaces
                ),
                candidates,
                None,
            );
        };
        if top.score < p.min_score {
            return MatchOutcome {
                runner_up,
                ..no(
                    format!(
                        "best candidate `{}` scored {:.3}, below min_score {:.3}",
                        top.model_id, top.score, p.min_score
                    ),
                    candidates,
                    Some(best),
                )
            };
        }
        if best.verified && best.verification.inlier_fraction < p.min_inlier_fraction {
            return MatchOutcome {
                runner_up,
                ..no(
                    format!(
                        "best candidate `{}` explains {:.3} of the range points, below min_inlier_fraction {:.3}",
                        top.model_id, best.verification.inlier_fraction, p.min_inlier_fraction
                    ),
                    candidates,
                    Some(best),
                )
            };
        }
        MatchOutcome {
            matched: true,
            reason: String::new(),
            mode,
            best: Some(best),
            runner_up,
            candidates,
            deskew: Deskew::NoMotion,
        }
    }
}

/// Whether scene surface `s` lies on some face of `model` at `pose` (normal and distance within the
/// matching tolerances, centroid within the face's extent).
fn explained(s: &SceneSurface, model: &MatchModel, pose: &Isometry3<f64>, p: &MatchParams) -> bool {
    let local = pose.inverse() * s.centroid;
    let n_local = pose.rotation.inverse() * s.normal;
    model.faces.iter().any(|f| {
        let near =
            (local - f.centroid).norm() <= f.radius_of_gyration_m * 2.0 + p.distance_tolerance_m;
        near && match (&s.kind, &f.kind) {
            (SurfaceKind::Plane { .. }, ModelFaceKind::Plane { normal, offset_m }) => {
                angle(&n_local, normal) <= 2.0 * p.normal_angle_tolerance_rad
                    && (normal.dot(&local.coords) - offset_m).abs() <= p.distance_tolerance_m
            }
            (SurfaceKind::Plane { .. }, ModelFaceKind::Cylinder { axis, .. }) => {
                is_strip(s, f)
                    && n_local.dot(axis).abs() <= (2.0 * p.normal_angle_tolerance_rad).sin()
            }
            (SurfaceKind::Cylinder { .. }, ModelFaceKind::Cylinder { .. })
            | (SurfaceKind::Sphere { .. }, ModelFaceKind::Sphere { .. }) => true,
            _ => false,
        }
    })
}

fn plane_residual(s: &SceneSurface, f: &crate::model::ModelFace, pose: &Isometry3<f64>) -> f64 {
    match f.kind {
        ModelFaceKind::Plane { normal, offset_m } => {
            let n = pose.rotation * normal;
            (n.dot(&s.centroid.coords) - offset_m - n.dot(&pose.translation.vector)).abs()
        }
        _ => s.fit_rms_m,
    }
}

/// Tracking gate on the whole attitude: `pose` within `tracking_angle_gate_rad` of the prediction or
/// of one of its symmetric equivalents. The per-face gates bound the normals only, which leaves the
/// rotation about a normal shared by every visible face free.
fn near_prediction(
    model: &MatchModel,
    prediction: &Isometry3<f64>,
    pose: &Isometry3<f64>,
    p: &MatchParams,
) -> bool {
    model
        .equivalent_poses(prediction)
        .iter()
        .chain(std::iter::once(prediction))
        .any(|e| e.rotation.angle_to(&pose.rotation) <= p.tracking_angle_gate_rad)
}

/// Whether two poses of `model` are the same up to its symmetry.
pub fn same_pose(
    model: &MatchModel,
    a: &Isometry3<f64>,
    b: &Isometry3<f64>,
    p: &MatchParams,
) -> bool {
    if (a.translation.vector - b.translation.vector).norm() > p.duplicate_pose_distance_m {
        // Symmetry is about the body origin, so equivalent poses share the translation.
        return false;
    }
    model
        .equivalent_poses(b)
        .iter()
        .any(|e| a.rotation.angle_to(&e.rotation) < p.duplicate_pose_angle_rad)
}

/// The reported covariance: the fit covariance plus the model-error floor
/// `diag(σp² I₃, σa² I₃)` with `σp = pose_position_floor_m + pose_position_floor_fraction · range`
/// and `σa = pose_attitude_floor_rad` (errors that do not average out over the samples: mesh chord
/// error, model mismatch). Independent of the fit, so the sum is a valid covariance of the total
/// error. The scan-motion error is not in it: [`crate::deskew::residual_covariance`], added by
/// [`Matcher::match_frame`].
pub fn honest_covariance(
    fit: &Matrix6<f64>,
    pose: &Isometry3<f64>,
    p: &MatchParams,
) -> Matrix6<f64> {
    let range = pose.translation.vector.norm();
    let sp = p.pose_position_floor_m + p.pose_position_floor_fraction * range;
    let sa = p.pose_attitude_floor_rad;
    let mut cov = *fit;
    for i in 0..3 {
        cov[(i, i)] += sp * sp;
        cov[(i + 3, i + 3)] += sa * sa;
    }
    cov
}
