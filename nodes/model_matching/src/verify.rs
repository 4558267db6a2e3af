//! Verification of a pose hypothesis against the raw range points, and point-to-plane refinement on
//! them.
//!
//! Two pixel samples are ray cast against the model at the hypothesised pose and compared with the
//! measured range: up to `samples` pixels **with a return** (every k-th, so the sample is dense on the
//! object however small it is in the image), and a regular **grid** of `samples / 2` pixels over the
//! image region covering the returns and the hypothesis' projected bounding sphere (to see model
//! surface where the scanner saw nothing). Each pixel is classified:
//!
//! | model | measured | class |
//! |---|---|---|
//! | hit at `r̂` | return at `r`, `|r − r̂| ≤ tol` | **inlier** (residual `r − r̂`) |
//! | hit at `r̂` | return at `r < r̂ − tol` | occluded by something in front (neutral) |
//! | hit at `r̂` | return at `r > r̂ + tol` | **violation**: the beam went through the model |
//! | hit | no return | **missing** (dark surface or gated; weighted by `missing_return_weight`) |
//! | miss | return within the model's bounding sphere | **unexplained** point (farther: something else, neutral) |
//!
//! `inlier_fraction = inliers / (inliers + violations + unexplained)` over the returns sample (the
//! share of the object's points the model explains), `support = inliers / (inliers + violations +
//! w·missing)` over the grid (the share of the predicted model surface the data confirms), and
//! `score = inlier_fraction · support`. `tol = range_tolerance_m + range_tolerance_fraction · r̂`.

use crate::fit::{covariance_from_information, perturb};
use crate::model::MatchModel;
use crate::scene::RangeFrame;
use nalgebra::{Isometry3, Matrix6, Point3, Vector3, Vector6};
use parry3d::query::Ray;
use parry3d::shape::CompositeShapeRef;

/// Settings of the verification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerifySettings {
    /// Approximate number of sampled pixels.
    pub samples: usize,
    /// Constant part of the inlier tolerance [m].
    pub range_tolerance_m: f64,
    /// Range-proportional part of the inlier tolerance [-].
    pub range_tolerance_fraction: f64,
    /// Weight of a missing return.
    pub missing_return_weight: f64,
}

impl VerifySettings {
    /// The full verification of the matcher's parameters (`verification_samples` pixels).
    pub fn from_params(p: &crate::params::MatchParams) -> Self {
        Self {
            samples: p.verification_samples,
            range_tolerance_m: p.range_tolerance_m,
            range_tolerance_fraction: p.range_tolerance_fraction,
            missing_return_weight: p.missing_return_weight,
        }
    }
}

/// One inlier sample (kept for the point-to-plane refinement).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InlierSample {
    /// Measured point in the scanner frame [m].
    pub point: Point3<f64>,
    /// Mesh triangle hit by the model ray.
    pub triangle: u32,
}

/// Outcome of verifying one hypothesis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Verification {
    /// Pixels sampled.
    pub sampled: usize,
    /// Inliers.
    pub inliers: usize,
    /// See-through violations.
    pub violations: usize,
    /// Predicted surface without a return.
    pub missing: usize,
    /// Returns the model does not explain.
    pub unexplained: usize,
    /// Returns in front of the model (occluders).
    pub occluded: usize,
    /// RMS range residual of the inliers [m].
    pub rms_residual_m: f64,
    /// Score in [0, 1].
    pub score: f64,
    /// Inlier fraction of the sampled returns in [0, 1].
    pub inlier_fraction: f64,
    /// Inlier samples.
    pub inlier_samples: Vec<InlierSample>,
    /// Face ids hit by inlier rays, with counts (to name the correspondences' residuals).
    pub face_residuals: Vec<(u16, usize, f64)>,
}

/// Per-frame sampling data shared by every hypothesis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameSamples {
    /// Pixels with a return, every k-th (row, column).
    pub returns: Vec<(usize, usize)>,
    /// Bounding box of all returns: (row range, column range), inclusive.
    pub bbox: Option<([usize; 2], [usize; 2])>,
}

impl FrameSamples {
    /// Index the returns of `frame`, keeping about `samples` of them.
    pub fn new(frame: &RangeFrame, samples: usize) -> Self {
        let mut all = Vec::new();
        let mut rows = [usize::MAX, 0];
        let mut cols = [usize::MAX, 0];
        for r in 0..frame.height {
            for c in 0..frame.width {
                if frame.range(r, c).is_some() {
                    all.push((r, c));
                    rows = [rows[0].min(r), rows[1].max(r)];
                    cols = [cols[0].min(c), cols[1].max(c)];
                }
            }
        }
        let step = (all.len() as f64 / samples.max(1) as f64).max(1.0);
        let mut returns = Vec::with_capacity(samples.min(all.len()));
        let mut x = 0.0;
        while (x as usize) < all.len() {
            returns.push(all[x as usize]);
            x += step;
        }
        Self {
            returns,
            bbox: (rows[0] != usize::MAX).then_some((rows, cols)),
        }
    }
}

fn projected_bbox(
    frame: &RangeFrame,
    center: &Point3<f64>,
    radius: f64,
) -> Option<([usize; 2], [usize; 2])> {
    let dist = center.coords.norm();
    if dist <= radius || dist == 0.0 {
        return Some((
            [0, frame.height.saturating_sub(1)],
            [0, frame.width.saturating_sub(1)],
        ));
    }
    let half = (radius / dist).asin() * 1.2;
    let az0 = center.x.atan2(center.z);
    let el0 = (-center.y).atan2(center.x.hypot(center.z));
    let cols: Vec<usize> = (0..frame.width)
        .filter(|&c| (frame.column_azimuth_rad[c] - az0).abs() <= half / el0.cos().max(0.05))
        .collect();
    let rows: Vec<usize> = (0..frame.height)
        .filter(|&r| (frame.row_elevation_rad[r] - el0).abs() <= half)
        .collect();
    match (rows.first(), rows.last(), cols.first(), cols.last()) {
        (Some(&r0), Some(&r1), Some(&c0), Some(&c1)) => Some(([r0, r1], [c0, c1])),
        _ => None,
    }
}

fn union(
    a: Option<([usize; 2], [usize; 2])>,
    b: Option<([usize; 2], [usize; 2])>,
) -> Option<([usize; 2], [usize; 2])> {
    match (a, b) {
        (Some(a), Some(b)) => Some((
            [a.0[0].min(b.0[0]), a.0[1].max(b.0[1])],
            [a.1[0].min(b.1[0]), a.1[1].max(b.1[1])],
        )),
        (x, None) | (None, x) => x,
    }
}

#[derive(Default)]
struct Counts {
    inliers: usize,
    violations: usize,
    missing: usize,
    unexplained: usize,
    occluded: usize,
}

/// Verify `scanner_from_target` of `model` against `frame`.
pub fn verify(
    model: &MatchModel,
    pose: &Isometry3<f64>,
    frame: &RangeFrame,
    samples: &FrameSamples,
    s: &VerifySettings,
) -> Verification {
    let mut v = Verification::default();
    let inv = pose.inverse();
    let origin_body = inv * Point3::origin();
    let o = parry3d::math::Point::new(
        origin_body.x as f32,
        origin_body.y as f32,
        origin_body.z as f32,
    );
    let composite = CompositeShapeRef(&model.mesh);
    let center = (pose * Point3::origin()).coords;
    let mut sum_sq = 0.0;
    let mut face_acc: Vec<(u16, usize, f64)> = Vec::new();
    let mut classify =
        |r: usize, c: usize, keep: bool, counts: &mut Counts, v: &mut Verification| {
            let (d, measured) = frame.ray(r, c);
            let db = inv.rotation * d;
            let ray = Ray::new(
                o,
                parry3d::math::Vector::new(db.x as f32, db.y as f32, db.z as f32),
            );
            let hit = composite.cast_local_ray(&ray, 1.0e4, false);
            match (hit, measured) {
                (Some((tri, toi)), Some(meas)) => {
                    let pred = f64::from(toi);
                    let tol = s.range_tolerance_m + s.range_tolerance_fraction * pred;
                    let res = meas - pred;
                    if res.abs() <= tol {
                        counts.inliers += 1;
                        if keep {
                            sum_sq += res * res;
                            v.inlier_samples.push(InlierSample {
                                point: Point3::from(d * meas),
                                triangle: tri,
                            });
                            let fid = model
                                .face_of_triangle
                                .get(tri as usize)
                                .copied()
                                .unwrap_or(0);
                            match face_acc.iter_mut().find(|e| e.0 == fid) {
                                Some(e) => {
                                    e.1 += 1;
                                    e.2 += res * res;
                                }
                                None => face_acc.push((fid, 1, res * res)),
                            }
                        }
                    } else if res < 0.0 {
                        counts.occluded += 1;
                    } else {
                        counts.violations += 1;
                    }
                }
                (Some(_), None) => counts.missing += 1,
                // A return the model does not explain counts against it only inside its bounding sphere:
                // farther away it belongs to something else in the scene (occluder, background structure).
                (None, Some(meas)) => {
                    if (d * meas - center).norm() <= model.bounding_radius_m + s.range_tolerance_m {
                        counts.unexplained += 1;
                    }
                }
                (None, None) => {}
            }
        };
    // Returns sample.
    let mut on_returns = Counts::default();
    for &(r, c) in &samples.returns {
        classify(r, c, true, &mut on_returns, &mut v);
    }
    // Grid sample.
    let mut on_grid = Counts::default();
    let region = union(
        samples.bbox,
        projected_bbox(frame, &(pose * Point3::origin()), model.bounding_radius_m),
    );
    let mut grid_n = 0;
    if let Some((rows, cols)) = region {
        let n_rows = rows[1] - rows[0] + 1;
        let n_cols = cols[1] - cols[0] + 1;
        let stride = ((n_rows * n_cols) as f64 / (s.samples / 2).max(1) as f64)
            .sqrt()
            .max(1.0);
        let mut fr = 0.0;
        while (fr as usize) < n_rows {
            let mut fc = (fr * 0.618_034) % stride;
            while (fc as usize) < n_cols {
                classify(
                    rows[0] + fr as usize,
                    cols[0] + fc as usize,
                    false,
                    &mut on_grid,
                    &mut v,
                );
                grid_n += 1;
                fc += stride;
            }
            fr += stride;
        }
    }
    v.sampled = samples.returns.len() + grid_n;
    v.inliers = on_returns.inliers;
    v.violations = on_returns.violations + on_grid.violations;
    v.missing = on_grid.missing;
    v.unexplained = on_returns.unexplained;
    v.occluded = on_returns.occluded + on_grid.occluded;
    let seen = on_returns.inliers + on_returns.violations + on_returns.unexplained;
    v.inlier_fraction = if seen > 0 {
        on_returns.inliers as f64 / seen as f64
    } else {
        0.0
    };
    let predicted = on_grid.inliers as f64
        + on_grid.violations as f64
        + s.missing_return_weight * on_grid.missing as f64;
    let support = if predicted > 0.0 {
        on_grid.inliers as f64 / predicted
    } else {
        0.0
    };
    v.score = v.inlier_fraction * support;
    v.rms_residual_m = if v.inliers > 0 {
        (sum_sq / v.inliers as f64).sqrt()
    } else {
        0.0
    };
    v.face_residuals = face_acc
        .into_iter()
        .map(|(f, n, ss)| (f, n, (ss / n as f64).sqrt()))
        .collect();
    v
}

/// Point-to-plane Gauss–Newton on the inlier samples of `ver` (correspondences fixed to the triangles
/// the model rays hit). Returns the refined pose and its covariance (from the residual scatter), or
/// `None` with fewer than 12 inliers.
pub fn refine_on_points(
    model: &MatchModel,
    pose: &Isometry3<f64>,
    ver: &Verification,
    iterations: usize,
) -> Option<(Isometry3<f64>, Matrix6<f64>)> {
    if ver.inlier_samples.len() < 12 {
        return None;
    }
    let planes: Vec<(Vector3<f64>, f64, Point3<f64>)> = ver
        .inlier_samples
        .iter()
        .filter_map(|s| {
            let n = *model.triangle_normals.get(s.triangle as usize)?;
            let idx = model.mesh.indices().get(s.triangle as usize)?;
            let v = model.mesh.vertices().get(idx[0] as usize)?;
            let vb = Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
            Some((n, n.dot(&vb), s.point))
        })
        .collect();
    let mut pose = *pose;
    let mut info = Matrix6::zeros();
    let mut sigma2 = 0.0;
    for _ in 0..iterations.max(1) {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        let mut abs_res = Vec::with_capacity(planes.len());
        for (n, c, x) in &planes {
            let ns = pose.rotation * n;
            let w = x.coords - pose.translation.vector;
            let r = ns.dot(&w) - c;
            let jt = -ns;
            let jr = ns.cross(&w);
            let j = Vector6::new(jt.x, jt.y, jt.z, jr.x, jr.y, jr.z);
            h += j * j.transpose();
            g += j * r;
            abs_res.push(r.abs());
        }
        // Robust noise scale (1.4826 MAD, corrected for the 6 fitted parameters): the inlier band
        // (5 cm + 0.2 % of the range) lets in mixed pixels at the silhouette and across edges, whose
        // few large residuals would inflate a mean-square scale several-fold at long range while
        // hardly moving the fit.
        let mid = abs_res.len() / 2;
        let mad = if abs_res.is_empty() {
            0.0
        } else {
            *abs_res.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let dof = planes.len() as f64 / (planes.len().saturating_sub(6).max(1)) as f64;
        sigma2 = (1.4826 * mad).powi(2) * dof;
        info = h;
        let damped = h + Matrix6::identity() * (1e-9 * h.trace().max(1e-12));
        let step = damped.lu().solve(&(-g))?;
        pose = perturb(&pose, &step);
        if step.norm() < 1e-9 {
            break;
        }
    }
    let cov = covariance_from_information(&(info / sigma2.max(1e-10)), 1e4);
    Some((pose, cov))
}
