//! Conversions between the `fts_msgs` messages and the matcher's types, with input checks against the
//! documentation of `msgs/fts_msgs/msg/`: a malformed surface (NaN, wrong parameter count, non-unit
//! normal, a normal that disagrees with the surface's parameters, a parameter covariance of the wrong
//! size or not symmetric positive semi-definite, no pixels or more than the map's valid pixels, an area
//! that is negative or larger than any surface within the scanner's range, a cylinder or sphere radius
//! that disagrees with the centroid's distance from the axis or centre, a fit RMS that is not a finite
//! non-negative length) is skipped and counted with the reason, never trusted; so is a vertex whose
//! position is not finite or whose position covariance is not finite, symmetric and positive
//! semi-definite. A malformed message (duplicate ids, no image size for a map with content, more valid
//! pixels than the image has; image size or encoding mismatch of a range frame) is an error.

use crate::matcher::MatchOutcome;
use crate::scene::{
    EdgeType, RangeFrame, Scene, SceneEdge, SceneSurface, SceneVertex, SurfaceKind,
};
use fts_msgs::geometry_msgs::{Pose, PoseWithCovariance, PoseWithCovarianceStamped};
use fts_msgs::msg::{
    CandidateScore, Correspondence, Edge, FeatureMap, FeaturePoint, ModelMatch, ScanInfo, Surface,
};
use fts_msgs::sensor_msgs::Image;
use fts_msgs::std_msgs::Header;
use nalgebra::{DMatrix, Matrix3, Point3, Vector3};

/// A malformed input message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// Two surfaces share an id.
    #[error("feature map: surface id {0} appears twice")]
    DuplicateSurfaceId(u32),
    /// The feature map's image size (`image_width` × `image_height`, the size of the range image it
    /// was segmented from) cannot hold its content.
    #[error("feature map: {0}")]
    ImageSize(String),
    /// The range image cannot be read.
    #[error("range image: {0}")]
    Image(String),
    /// The range image and scan info disagree or the scan info is inconsistent.
    #[error("range image / scan info: {0}")]
    Scan(String),
    /// The range frame is in another frame than its feature map.
    #[error("the range image is in '{range}', its feature map in '{map}': not used")]
    FrameMismatch {
        /// The range image's frame_id.
        range: String,
        /// The feature map's frame_id.
        map: String,
    },
}

/// What the conversion of a feature map skipped, for `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputReport {
    /// Surfaces skipped, with the reason.
    pub skipped_surfaces: Vec<(u32, String)>,
    /// Ids of well-formed general quadric surfaces (`TYPE_QUADRIC`: a dish, a cone): valid
    /// segmentation output that no model face (plane, cylinder, sphere) corresponds to, left out
    /// of the matching and counted apart from the malformed ones.
    pub ignored_quadrics: Vec<u32>,
    /// Edges skipped (unknown type or surface, or a surface joined to itself).
    pub skipped_edges: usize,
    /// Vertices skipped, with the reason.
    pub skipped_vertices: Vec<(u32, String)>,
}

fn finite_point(p: &fts_msgs::geometry_msgs::Point) -> Option<Point3<f64>> {
    let q = Point3::new(p.x, p.y, p.z);
    q.coords.iter().all(|c| c.is_finite()).then_some(q)
}

fn finite_vec(v: &fts_msgs::geometry_msgs::Vector3) -> Option<Vector3<f64>> {
    let q = Vector3::new(v.x, v.y, v.z);
    q.iter().all(|c| c.is_finite()).then_some(q)
}

/// Tolerance of a unit vector's norm, and of the agreement of two unit directions (chord length,
/// ≈ the angle in rad): 1e-3, the suite's unit-normal and unit-quaternion tolerance. Segmentation
/// publishes these vectors normalised in f64 (errors ~1e-16), so 1e-3 only refuses real
/// inconsistencies (a flipped normal is 2 away, one 1° off is 0.017).
const UNIT_TOLERANCE: f64 = 1e-3;

/// Relative tolerance of a parameter covariance's symmetry and positive semi-definiteness, against
/// its largest diagonal entry. Segmentation computes the covariances in f64 (ε = 2.2e-16); on the
/// recorded docking frames the asymmetry is ≤ 4e-17 and the smallest eigenvalue ≥ −3e-16 of the
/// largest variance (a plane's covariance is rank 3, so its smallest eigenvalue is rounding noise
/// about 0). 1e-9 leaves six orders of magnitude for ill-conditioned fits while any negative
/// variance that means something is refused.
const COVARIANCE_RELATIVE_TOLERANCE: f64 = 1e-9;

/// Farthest range at which a surface can have been measured \[m\]: 10 km, the default
/// `max_range_m` of `config/scanner_driver.yaml` (the scanner's farthest return, above the 5 mi = 8 km
/// of the paper's Table 1) and the reach of [`crate::synthetic`]'s ray cast. Every pixel of a surface
/// is a return, so its visible region lies in the ball of this radius about the scanner (a scanner
/// configured to reach farther needs this raised with it).
pub const MAX_RANGE_M: f64 = 1.0e4;

/// Largest visible area of a surface \[m²\]: `4π MAX_RANGE_M²` (1.3e9 m²), the area of the sphere
/// that bounds the scanner's reach. A plane, cylinder or sphere is the boundary of a convex body `K`
/// (half-space, solid cylinder, ball); its part inside the ball `B` of radius [`MAX_RANGE_M`] is part
/// of the boundary of the convex body `K ∩ B ⊆ B`, and the surface area of convex bodies is monotone
/// under inclusion, so no surface the scanner saw has more area than `∂B`.
pub const MAX_SURFACE_AREA_M2: f64 = 4.0 * std::f64::consts::PI * MAX_RANGE_M * MAX_RANGE_M;

/// The radius `r` of a cylinder or sphere agrees with `d`, its centroid's distance from the axis
/// (centre), or why not. `Surface.msg`'s centroid is that of the visible region, the points of which
/// are within their residual of the surface: `d ≤ r + tol` (the distance from an axis or a centre is
/// convex, so the centroid is no farther than the points' mean distance). Seen from one point outside
/// it, the visible part of a cylinder spans less than half its circumference and that of a sphere is
/// less than a hemisphere, which puts the centroid at least `2r/π` (cylinder) or `r/2` (sphere) from
/// the axis or centre, more when its pixels thin out towards grazing incidence; `r/2` is taken for
/// both. `tol` is the fit RMS plus 3σ of the radius and of the axis point (centre) from the parameter
/// covariance. A radius of 1e300 on a surface a few metres across fails the lower bound.
fn radius_agrees(r: f64, d: f64, tol: f64, what: &str) -> Result<(), String> {
    let (lo, hi) = (0.5 * (r - tol), r + tol);
    if (lo..=hi).contains(&d) {
        Ok(())
    } else {
        Err(format!(
            "{what} radius {} m disagrees with the centroid's distance {} m from the {} (expected {} to {} m)",
            length(r),
            length(d),
            if what == "cylinder" { "axis" } else { "centre" },
            length(lo),
            length(hi)
        ))
    }
}

/// A length for a message: 4 decimals from 0.1 mm to 100 km, in exponent notation beyond.
fn length(x: f64) -> String {
    if x == 0.0 || (1e-4..1e5).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:e}")
    }
}

fn unit(v: Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    ((n - 1.0).abs() < UNIT_TOLERANCE).then(|| v / n)
}

/// The `k`×`k` parameter covariance of a surface as `Surface.msg` documents it (row-major,
/// `len = len(parameters)²`, a covariance: finite, symmetric, positive semi-definite), or why not.
fn parameter_covariance(s: &Surface, k: usize) -> Result<DMatrix<f64>, String> {
    let c = &s.parameter_covariance;
    if c.len() != k * k {
        return Err(format!(
            "parameter_covariance has {} entries, {k} parameters need {}",
            c.len(),
            k * k
        ));
    }
    covariance(c, k, "parameter covariance")
}

/// The row-major `k`×`k` covariance `c` (`c.len() == k²`) if it is one: finite, symmetric and positive
/// semi-definite to [`COVARIANCE_RELATIVE_TOLERANCE`]; or why not, naming it `what`.
fn covariance(c: &[f64], k: usize, what: &str) -> Result<DMatrix<f64>, String> {
    if !c.iter().all(|x| x.is_finite()) {
        return Err(format!("non-finite {what}"));
    }
    let m = DMatrix::from_row_slice(k, k, c);
    let scale = m.diagonal().amax();
    let tol = COVARIANCE_RELATIVE_TOLERANCE * scale;
    if let Some(i) = (0..k).find(|&i| m[(i, i)] < -tol) {
        return Err(format!(
            "{what} has a negative variance ({} at [{i}][{i}])",
            m[(i, i)]
        ));
    }
    let asymmetry = (&m - m.transpose()).abs().max();
    if asymmetry > tol {
        return Err(format!(
            "{what} is not symmetric (|C - Cᵀ| up to {asymmetry:e}, largest variance {scale:e})"
        ));
    }
    let min_eigenvalue = ((&m + m.transpose()) * 0.5).symmetric_eigenvalues().min();
    if min_eigenvalue < -tol {
        return Err(format!(
            "{what} is not positive semi-definite (eigenvalue {min_eigenvalue:e}, largest variance {scale:e})"
        ));
    }
    Ok(m)
}

/// `normal` and `expected` (both unit) agree to [`UNIT_TOLERANCE`], or why not.
fn same_direction(
    normal: &Vector3<f64>,
    expected: &Vector3<f64>,
    what: &str,
) -> Result<(), String> {
    let off = (normal - expected).norm();
    if off <= UNIT_TOLERANCE {
        Ok(())
    } else {
        Err(format!(
            "normal ({:.4}, {:.4}, {:.4}) disagrees with {what} ({:.4}, {:.4}, {:.4})",
            normal.x, normal.y, normal.z, expected.x, expected.y, expected.z
        ))
    }
}

/// One surface, or why it is unusable.
fn surface(s: &Surface) -> Result<SceneSurface, String> {
    let p = &s.parameters;
    if !p.iter().all(|x| x.is_finite()) {
        return Err("non-finite parameters".into());
    }
    let centroid = finite_point(&s.centroid).ok_or("non-finite centroid")?;
    let normal = finite_vec(&s.normal)
        .and_then(unit)
        .ok_or("normal is not a finite unit vector")?;
    if !(s.area_m2.is_finite() && s.area_m2 >= 0.0) {
        return Err(format!("area_m2 = {} is not finite and >= 0", s.area_m2));
    }
    if s.area_m2 == 0.0 && s.pixel_count > 0 {
        return Err(format!(
            "area_m2 = 0 for a surface of {} pixels (each pixel has a footprint)",
            s.pixel_count
        ));
    }
    if s.area_m2 > MAX_SURFACE_AREA_M2 {
        return Err(format!(
            "area_m2 = {:e} is more than any surface within the scanner's {MAX_RANGE_M} m range can have ({MAX_SURFACE_AREA_M2:.3e})",
            s.area_m2
        ));
    }
    // A surface is a region of pixels (its centroid, area and fit are of those pixels).
    if s.pixel_count == 0 {
        return Err("pixel_count = 0: a surface of no pixels".into());
    }
    // Surface.msg: the RMS of the point-to-surface residual [m], a non-negative length.
    if !(s.fit_rms_m.is_finite() && s.fit_rms_m >= 0.0) {
        return Err(format!(
            "fit_rms_m = {} is not a finite length >= 0",
            s.fit_rms_m
        ));
    }
    let need = match s.r#type {
        Surface::TYPE_PLANE => 4,
        Surface::TYPE_CYLINDER => 7,
        Surface::TYPE_SPHERE => 4,
        // Well-formed quadrics are set aside before this (`ignored_quadrics`); non-finite
        // parameters were refused above.
        Surface::TYPE_QUADRIC => {
            return Err(format!(
                "quadric with {} parameters, 10 expected",
                s.parameters.len()
            ));
        }
        t => return Err(format!("unknown surface type {t}")),
    };
    if p.len() != need {
        return Err(format!(
            "type {} needs {need} parameters, got {}",
            s.r#type,
            p.len()
        ));
    }
    let c = parameter_covariance(s, need)?;
    let (kind, normal_sigma_rad, offset_sigma_m) = match s.r#type {
        Surface::TYPE_PLANE => {
            let n = unit(Vector3::new(p[0], p[1], p[2])).ok_or("plane normal is not unit")?;
            // Surface.msg: for planes `normal` is the plane normal (n of the parameters, towards
            // the sensor).
            same_direction(&normal, &n, "the plane normal of the parameters")?;
            let tr = c[(0, 0)] + c[(1, 1)] + c[(2, 2)];
            let j = nalgebra::DVector::from_vec(vec![-centroid.x, -centroid.y, -centroid.z, 1.0]);
            let var_d = (j.transpose() * &c * &j)[(0, 0)];
            (
                SurfaceKind::Plane {
                    normal: n,
                    offset_m: p[3],
                },
                (tr.max(0.0) / 2.0).sqrt(),
                var_d.max(0.0).sqrt(),
            )
        }
        Surface::TYPE_CYLINDER => {
            let a = unit(Vector3::new(p[0], p[1], p[2])).ok_or("cylinder axis is not unit")?;
            if p[6] <= 0.0 {
                return Err(format!("cylinder radius {} <= 0", p[6]));
            }
            let point = Point3::new(p[3], p[4], p[5]);
            // The outward normal at the centroid points away from the axis, across it.
            let w = centroid - point;
            let radial = (w - a * w.dot(&a))
                .try_normalize(1e-12)
                .ok_or("cylinder centroid is on the axis")?;
            same_direction(
                &normal,
                &radial,
                "the cylinder's radial direction at the centroid",
            )?;
            let tol = s.fit_rms_m
                + 3.0
                    * (c[(6, 6)] + c[(3, 3)] + c[(4, 4)] + c[(5, 5)])
                        .max(0.0)
                        .sqrt();
            radius_agrees(p[6], (w - a * w.dot(&a)).norm(), tol, "cylinder")?;
            (
                SurfaceKind::Cylinder {
                    axis: a,
                    point,
                    radius_m: p[6],
                },
                ((c[(0, 0)] + c[(1, 1)] + c[(2, 2)]).max(0.0) / 2.0).sqrt(),
                ((c[(3, 3)] + c[(4, 4)] + c[(5, 5)]).max(0.0) / 2.0).sqrt(),
            )
        }
        _ => {
            if p[3] <= 0.0 {
                return Err(format!("sphere radius {} <= 0", p[3]));
            }
            let center = Point3::new(p[0], p[1], p[2]);
            // The outward normal at the centroid points away from the centre.
            let radial = (centroid - center)
                .try_normalize(1e-12)
                .ok_or("sphere centroid is at the centre")?;
            same_direction(
                &normal,
                &radial,
                "the sphere's radial direction at the centroid",
            )?;
            let tol = s.fit_rms_m
                + 3.0
                    * (c[(3, 3)] + c[(0, 0)] + c[(1, 1)] + c[(2, 2)])
                        .max(0.0)
                        .sqrt();
            radius_agrees(p[3], (centroid - center).norm(), tol, "sphere")?;
            (
                SurfaceKind::Sphere {
                    center,
                    radius_m: p[3],
                },
                0.0,
                ((c[(0, 0)] + c[(1, 1)] + c[(2, 2)]).max(0.0) / 3.0).sqrt(),
            )
        }
    };
    Ok(SceneSurface {
        id: s.id,
        kind,
        normal,
        centroid,
        area_m2: s.area_m2,
        pixel_count: s.pixel_count,
        fit_rms_m: s.fit_rms_m,
        normal_sigma_rad,
        offset_sigma_m,
        adjacent: s.adjacent_surface_ids.clone(),
    })
}

/// The feature map's image size holds its content, or why not. `image_width` × `image_height` is the
/// size of the range image the map was segmented from (segmentation copies `ScanInfo`'s), and its
/// surfaces and noise regions are regions of that image's `valid_pixels` (pixels with a return).
fn image_size(map: &FeatureMap) -> Result<(), InputError> {
    let (w, h) = (map.image_width, map.image_height);
    let image_pixels = u64::from(w) * u64::from(h);
    if image_pixels == 0 && !(map.surfaces.is_empty() && map.valid_pixels == 0) {
        return Err(InputError::ImageSize(format!(
            "image_width × image_height = {w}×{h} holds no pixels, but the map has {} surfaces and {} valid pixels",
            map.surfaces.len(),
            map.valid_pixels
        )));
    }
    if u64::from(map.valid_pixels) > image_pixels {
        return Err(InputError::ImageSize(format!(
            "valid_pixels = {} is more than the {w}×{h} image has",
            map.valid_pixels
        )));
    }
    // Surfaces and noise regions are disjoint regions of the valid pixels.
    let regions: u64 = map
        .surfaces
        .iter()
        .map(|s| u64::from(s.pixel_count))
        .sum::<u64>()
        + u64::from(map.noise_pixels);
    if regions > u64::from(map.valid_pixels) {
        return Err(InputError::ImageSize(format!(
            "the surfaces' pixel_count and noise_pixels add up to {regions}, more than valid_pixels = {}",
            map.valid_pixels
        )));
    }
    Ok(())
}

/// A vertex's `surface_ids`: three or more distinct surfaces (Vertex.msg), each a surface of the
/// map (`in_map`), or why not.
fn vertex_surfaces(ids: &[u32], in_map: impl Fn(u32) -> bool) -> Result<(), String> {
    let mut distinct = ids.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.len() < 3 {
        return Err(format!(
            "a vertex joins three or more surfaces, this one names {} ({ids:?})",
            distinct.len()
        ));
    }
    match distinct.into_iter().find(|&id| !in_map(id)) {
        Some(id) => Err(format!("surface {id} is not in the map")),
        None => Ok(()),
    }
}

/// Convert a feature map.
///
/// # Errors
/// [`InputError::DuplicateSurfaceId`], [`InputError::ImageSize`].
pub fn scene_from_feature_map(map: &FeatureMap) -> Result<(Scene, InputReport), InputError> {
    let mut report = InputReport::default();
    let mut scene = Scene::default();
    let mut ids: Vec<u32> = map.surfaces.iter().map(|s| s.id).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(InputError::DuplicateSurfaceId(w[0]));
    }
    image_size(map)?;
    for s in &map.surfaces {
        if s.r#type == Surface::TYPE_QUADRIC
            && s.parameters.len() == 10
            && s.parameters.iter().all(|x| x.is_finite())
        {
            report.ignored_quadrics.push(s.id);
            continue;
        }
        // (That the pixels are among the map's valid pixels is checked for all surfaces
        // together, by `image_size`.)
        match surface(s) {
            Ok(x) => scene.surfaces.push(x),
            Err(reason) => report.skipped_surfaces.push((s.id, reason)),
        }
    }
    let known = |id: u32| scene.surfaces.iter().any(|s| s.id == id);
    for e in &map.edges {
        let t = match e.r#type {
            Edge::TYPE_CONVEX_ROOF => EdgeType::ConvexRoof,
            Edge::TYPE_CONCAVE_ROOF => EdgeType::ConcaveRoof,
            Edge::TYPE_OCCLUDING_STEP => EdgeType::OccludingStep,
            _ => {
                report.skipped_edges += 1;
                continue;
            }
        };
        // An edge joins two surfaces that exist; one from a surface to itself is no edge.
        if !known(e.surface_a) || !known(e.surface_b) || e.surface_a == e.surface_b {
            report.skipped_edges += 1;
            continue;
        }
        scene.edges.push(SceneEdge {
            edge_type: t,
            surface_a: e.surface_a,
            surface_b: e.surface_b,
        });
    }
    // Vertex.msg: a point where three or more surfaces meet (surfaces of the map: one that is
    // skipped or ignored here leaves the vertex a vertex), its position and its row-major 3×3
    // covariance [m²].
    let in_map = |id: u32| ids.binary_search(&id).is_ok();
    for v in &map.vertices {
        let checked = vertex_surfaces(&v.surface_ids, in_map)
            .and_then(|()| {
                finite_point(&v.position).ok_or_else(|| "non-finite position".to_string())
            })
            .and_then(|p| {
                Ok((
                    p,
                    covariance(&v.position_covariance, 3, "position covariance")?,
                ))
            });
        match checked {
            Ok((position, _)) => scene.vertices.push(SceneVertex {
                position,
                covariance: Matrix3::from_row_slice(&v.position_covariance),
                surface_ids: v.surface_ids.clone(),
            }),
            Err(reason) => report.skipped_vertices.push((v.id, reason)),
        }
    }
    Ok((scene, report))
}

/// Build a range frame from a `32FC1` range image and its scan info.
///
/// # Errors
/// [`InputError::Image`] for a wrong encoding or size, [`InputError::Scan`] for inconsistent metadata.
pub fn range_frame_from_msgs(range: &Image, info: &ScanInfo) -> Result<RangeFrame, InputError> {
    let pixels: Vec<f32> = fts_msgs::image::pixels_of_size(range, info.width, info.height)
        .map_err(|e| InputError::Image(e.to_string()))?;
    let mut rows = Vec::with_capacity(info.row_reference_from_scanner.len());
    for (i, q) in info.row_reference_from_scanner.iter().enumerate() {
        // As segmentation: a row attitude must be a unit quaternion (within 1e-3), not one that
        // normalising would turn into a large rotation.
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        rows.push(
            q.to_unit()
                .filter(|_| (norm - 1.0).abs() <= 1e-3)
                .ok_or_else(|| {
                    InputError::Scan(format!(
                        "row_reference_from_scanner[{i}] = ({}, {}, {}, {}) has norm {norm}, expected 1",
                        q.x, q.y, q.z, q.w
                    ))
                })?,
        );
    }
    let frame = RangeFrame {
        width: info.width as usize,
        height: info.height as usize,
        column_azimuth_rad: info.column_azimuth_rad.clone(),
        row_elevation_rad: info.row_elevation_rad.clone(),
        row_reference_from_scanner: rows,
        range_m: pixels,
        row_time_offset_s: info.row_time_offset_s.clone(),
        column_time_offset_s: info.column_time_offset_s.clone(),
        deskew: None,
    };
    frame
        .validate()
        .map_err(|e| InputError::Scan(e.to_string()))?;
    Ok(frame)
}

fn covariance_array(m: &nalgebra::Matrix6<f64>) -> [f64; 36] {
    let mut out = [0.0; 36];
    for r in 0..6 {
        for c in 0..6 {
            out[r * 6 + c] = m[(r, c)];
        }
    }
    out
}

/// The `ModelMatch` message of an outcome.
pub fn model_match_msg(
    outcome: &MatchOutcome,
    header: Header,
    processing_time_s: f64,
) -> ModelMatch {
    let mut msg = ModelMatch {
        header,
        matched: outcome.matched,
        reason: outcome.reason.clone(),
        mode: outcome.mode.as_str().into(),
        candidates: outcome
            .candidates
            .iter()
            .map(|c| CandidateScore {
                model_id: c.model_id.clone(),
                score: c.score,
                matched_surfaces: c.matched_surfaces as u32,
                inlier_fraction: c.inlier_fraction,
            })
            .collect(),
        processing_time_s,
        ..Default::default()
    };
    if let Some((id, s)) = &outcome.runner_up {
        msg.runner_up_model_id = id.clone();
        msg.runner_up_score = *s;
    }
    if let (true, Some(b)) = (outcome.matched, &outcome.best) {
        msg.model_id = b.model_id.clone();
        msg.score = b.score;
        msg.pose = PoseWithCovariance {
            pose: Pose::from(b.pose),
            covariance: covariance_array(&b.covariance),
        };
        msg.equivalent_poses = b.equivalent_poses.iter().map(|p| Pose::from(*p)).collect();
        msg.correspondences = b
            .correspondences
            .iter()
            .map(|c| Correspondence {
                scene_surface_id: c.scene_surface_id,
                model_surface_id: c.model_face.clone(),
                residual_m: c.residual_m,
            })
            .collect();
        msg.feature_points = b
            .feature_points
            .iter()
            .map(|(n, p)| FeaturePoint {
                name: n.clone(),
                position: (*p).into(),
            })
            .collect();
        msg.inlier_fraction = b.verification.inlier_fraction;
        msg.rms_residual_m = b.verification.rms_residual_m;
    } else if let Some(b) = &outcome.best {
        // Not matched: keep the best candidate's score for diagnostics, no pose.
        msg.score = b.score;
    }
    msg
}

/// The pose measurement of a matched outcome (`None` when not matched).
pub fn pose_msg(outcome: &MatchOutcome, header: Header) -> Option<PoseWithCovarianceStamped> {
    let b = outcome.best.as_ref().filter(|_| outcome.matched)?;
    Some(PoseWithCovarianceStamped {
        header,
        pose: PoseWithCovariance {
            pose: Pose::from(b.pose),
            covariance: covariance_array(&b.covariance),
        },
    })
}

/// Seconds of a ROS time.
pub fn seconds(t: &fts_msgs::builtin_interfaces::Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

/// Largest relative speed taken from an odometry twist \[m/s\] (docking and proximity
/// operations are below a few m/s; beyond this the twist is a corrupted message).
pub const MAX_TWIST_SPEED_M_S: f64 = 100.0;
/// Largest relative angular rate taken from an odometry twist \[rad/s\] (a fast tumble is
/// under 1 rad/s; 10 rad/s turns the target through 0.5 rad in a 50 ms scan).
pub const MAX_TWIST_RATE_RAD_S: f64 = 10.0;

/// A tracking prediction from pose_kalman's odometry (`scanner_from_target` with the target's twist in
/// the target frame), extrapolated at constant velocity to `stamp_s`, with the twist in reference axes
/// as the scan motion to de-skew with. `None` when the odometry is not
/// in `frame_id`, not finite, older (or newer) than `max_age_s`, or its twist beyond
/// [`MAX_TWIST_SPEED_M_S`] or [`MAX_TWIST_RATE_RAD_S`].
pub fn prediction_from_odometry(
    odom: &fts_msgs::nav_msgs::Odometry,
    frame_id: &str,
    model_id: &str,
    stamp_s: f64,
    max_age_s: f64,
) -> Option<crate::matcher::Prediction> {
    if !odom.header.frame_id.is_empty() && !frame_id.is_empty() && odom.header.frame_id != frame_id
    {
        return None;
    }
    let pose = odom.pose.pose.to_isometry()?;
    let dt = stamp_s - seconds(&odom.header.stamp);
    if !dt.is_finite() || dt.abs() > max_age_s {
        return None;
    }
    let v = odom.twist.twist.linear;
    let w = odom.twist.twist.angular;
    let v = Vector3::new(v.x, v.y, v.z);
    let w = Vector3::new(w.x, w.y, w.z);
    if !(v.iter().all(|x| x.is_finite()) && w.iter().all(|x| x.is_finite())) {
        return None;
    }
    if v.norm() > MAX_TWIST_SPEED_M_S || w.norm() > MAX_TWIST_RATE_RAD_S {
        return None;
    }
    // Twist in the child (target) frame: p' = p + R v dt, R' = R exp(w dt).
    let translation = pose.translation.vector + pose.rotation * v * dt;
    let rotation = pose.rotation * nalgebra::UnitQuaternion::from_scaled_axis(w * dt);
    // The scan motion in reference axes: both twist parts are in target axes (the angular one relative
    // to the reference frame, pose_kalman's `Estimate::body_twist`), the covariance rotated blockwise.
    let r = rotation.to_rotation_matrix().into_inner();
    let mut rr = nalgebra::Matrix6::zeros();
    rr.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    rr.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    let twist_cov = nalgebra::Matrix6::from_row_slice(&odom.twist.covariance);
    let motion = crate::deskew::TargetMotion {
        origin_m: translation.into(),
        velocity_m_s: r * v,
        angular_velocity_rad_s: r * w,
        covariance: rr * twist_cov * rr.transpose(),
    };
    Some(crate::matcher::Prediction {
        model_id: model_id.to_string(),
        scanner_from_target: nalgebra::Isometry3::from_parts(translation.into(), rotation),
        // A twist covariance that is not finite or marks a part unmeasured (pose_kalman's 1e6 variance
        // before the attitude is known) gives no de-skew: the acquisition prior covers it.
        motion: (motion.is_finite() && (0..6).all(|i| twist_cov[(i, i)] < 1.0)).then_some(motion),
    })
}

/// Range images and scan infos waiting for the feature map of their frame (matched by stamp).
#[derive(Debug, Default)]
pub struct RangeBuffer {
    images: std::collections::VecDeque<Image>,
    infos: std::collections::VecDeque<ScanInfo>,
}

/// Frames kept while waiting for their feature map.
pub const RANGE_BUFFER_DEPTH: usize = 8;

impl RangeBuffer {
    /// Keep a range image (oldest dropped beyond [`RANGE_BUFFER_DEPTH`]).
    pub fn push_image(&mut self, image: Image) {
        self.images.push_back(image);
        while self.images.len() > RANGE_BUFFER_DEPTH {
            self.images.pop_front();
        }
    }

    /// Keep a scan info.
    pub fn push_info(&mut self, info: ScanInfo) {
        self.infos.push_back(info);
        while self.infos.len() > RANGE_BUFFER_DEPTH {
            self.infos.pop_front();
        }
    }

    /// The range frame with exactly this stamp, if both parts arrived (`None`), or the conversion
    /// error; [`InputError::FrameMismatch`] if its image is not in `frame_id` (the feature map's;
    /// an empty name on either side is not checked).
    pub fn take(
        &mut self,
        stamp: &fts_msgs::builtin_interfaces::Time,
        frame_id: &str,
    ) -> Option<Result<RangeFrame, InputError>> {
        let i = self.images.iter().position(|m| m.header.stamp == *stamp)?;
        let j = self.infos.iter().position(|m| m.header.stamp == *stamp)?;
        let image = self.images.remove(i)?;
        let info = self.infos.remove(j)?;
        // Older frames will never be matched now.
        let t = seconds(stamp);
        self.images.retain(|m| seconds(&m.header.stamp) > t);
        self.infos.retain(|m| seconds(&m.header.stamp) > t);
        let range_frame = &image.header.frame_id;
        if !range_frame.is_empty() && !frame_id.is_empty() && range_frame != frame_id {
            return Some(Err(InputError::FrameMismatch {
                range: range_frame.clone(),
                map: frame_id.to_string(),
            }));
        }
        Some(range_frame_from_msgs(&image, &info))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn odometry(v: [f64; 3], w: [f64; 3]) -> fts_msgs::nav_msgs::Odometry {
        let mut o = fts_msgs::nav_msgs::Odometry::default();
        o.header.frame_id = "scanner_optical_frame".into();
        o.header.stamp.sec = 10;
        o.pose.pose.position.z = 20.0;
        (
            o.twist.twist.linear.x,
            o.twist.twist.linear.y,
            o.twist.twist.linear.z,
        ) = (v[0], v[1], v[2]);
        (
            o.twist.twist.angular.x,
            o.twist.twist.angular.y,
            o.twist.twist.angular.z,
        ) = (w[0], w[1], w[2]);
        o
    }

    #[test]
    fn row_attitudes_must_be_unit_quaternions() {
        let (w, h) = (3u32, 2u32);
        let image = fts_msgs::image::image_from_pixels(
            fts_msgs::std_msgs::Header::default(),
            w,
            h,
            &[10.0f32; 6],
        );
        let mut info = ScanInfo {
            width: w,
            height: h,
            column_azimuth_rad: vec![-0.01, 0.0, 0.01],
            row_elevation_rad: vec![0.005, -0.005],
            row_time_offset_s: vec![0.0, 0.01],
            column_time_offset_s: vec![0.0, 0.001, 0.002],
            row_reference_from_scanner: vec![Default::default(); 2],
            ..Default::default()
        };
        assert!(range_frame_from_msgs(&image, &info).is_ok());
        // w = 0 left as 1e-3-norm quaternions: normalising them would turn the rows by large
        // rotations.
        info.row_reference_from_scanner[1].w = 0.0;
        info.row_reference_from_scanner[1].x = 1e-3;
        let e = range_frame_from_msgs(&image, &info).unwrap_err();
        assert!(
            e.to_string().contains("row_reference_from_scanner[1]"),
            "{e}"
        );
        assert!(e.to_string().contains("norm"), "{e}");
    }

    #[test]
    fn odometry_predicts_at_constant_velocity_and_refuses_implausible_twists() {
        let frame = "scanner_optical_frame";
        let p = prediction_from_odometry(
            &odometry([0.0, 0.0, -0.5], [0.0, 0.1, 0.0]),
            frame,
            "m",
            10.2,
            1.0,
        )
        .unwrap();
        // p' = p + v dt (identity attitude at first), within the rotation over 0.2 s.
        assert!((p.scanner_from_target.translation.vector.z - 19.9).abs() < 1e-12);
        assert!((p.scanner_from_target.rotation.angle() - 0.02).abs() < 1e-12);
        // Beyond the plausible speed or rate: a corrupted message, no prediction.
        for (v, w) in [
            ([1e6, 0.0, 0.0], [0.0; 3]),
            ([0.0; 3], [0.0, 0.0, 1e6]),
            ([0.0, 0.0, MAX_TWIST_SPEED_M_S * 1.01], [0.0; 3]),
            ([0.0; 3], [MAX_TWIST_RATE_RAD_S * 1.01, 0.0, 0.0]),
        ] {
            assert!(prediction_from_odometry(&odometry(v, w), frame, "m", 10.2, 1.0).is_none());
        }
        // Another frame, or too old.
        assert!(
            prediction_from_odometry(&odometry([0.0; 3], [0.0; 3]), "other", "m", 10.2, 1.0)
                .is_none()
        );
        assert!(
            prediction_from_odometry(&odometry([0.0; 3], [0.0; 3]), frame, "m", 12.0, 1.0)
                .is_none()
        );
    }
}
