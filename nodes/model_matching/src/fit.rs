//! Pose from correspondences: the initial hypothesis by the paper's three-point construction (feature
//! points from plane triples) or, when no plane triple spans space, by a weighted Wahba solution over the
//! matched directions; then Gauss–Newton least squares over every correspondence (plane normals and
//! offsets, cylinder axes, sphere centres, weak centroid priors) with the covariance of the fit.
//!
//! Pose perturbation convention (also the covariance's): `scanner_from_target ← (exp([δθ]×)·R, t + δt)`,
//! `δ = (δt_x, δt_y, δt_z, δθ_x, δθ_y, δθ_z)` in the scanner optical frame; this is the 6×6 order of
//! `geometry_msgs/PoseWithCovariance`.

use crate::model::{MatchModel, ModelFaceKind};
use crate::scene::{SceneSurface, SurfaceKind};
use crate::three_point::{ThreePointLimits, pose_from_three_points};
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Matrix6, Point3, Translation3, UnitQuaternion, Vector3,
    Vector6,
};

/// A pairing of scene surface `scene` (index into the scene surfaces) with oriented model face `face`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pairing {
    /// Index into the scene surfaces.
    pub scene: usize,
    /// Index into [`MatchModel::faces`].
    pub face: usize,
}

/// A fitted pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFit {
    /// `scanner_from_target`.
    pub pose: Isometry3<f64>,
    /// 6×6 covariance (see the module documentation for the order).
    pub covariance: Matrix6<f64>,
    /// Sum of squared whitened residuals.
    pub chi2: f64,
    /// Degrees of freedom (residuals minus 6, at least 1).
    pub dof: usize,
    /// The initial pose came from the three-point construction (otherwise from Wahba).
    pub from_three_points: bool,
}

/// Uncertainties used by the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSigmas {
    /// Floor on normal uncertainty [rad].
    pub min_normal_sigma_rad: f64,
    /// Floor on offset uncertainty [m].
    pub min_offset_sigma_m: f64,
    /// Minimum triangle angle for the three-point construction [rad].
    pub min_triangle_angle_rad: f64,
}

/// Apply a perturbation (module convention).
pub fn perturb(pose: &Isometry3<f64>, d: &Vector6<f64>) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])) * pose.rotation;
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + Vector3::new(d[0], d[1], d[2])),
        rot,
    )
}

/// Initial pose of a set of pairings, `None` when the pairings leave the attitude undetermined.
pub fn initial_pose(
    scene: &[SceneSurface],
    model: &MatchModel,
    pairings: &[Pairing],
    sigmas: &FitSigmas,
) -> Option<(Isometry3<f64>, bool)> {
    // Plane pairings.
    let planes: Vec<(Vector3<f64>, f64, Vector3<f64>, f64)> = pairings
        .iter()
        .filter_map(
            |p| match (&scene[p.scene].kind, &model.faces[p.face].kind) {
                (
                    SurfaceKind::Plane { normal, offset_m },
                    ModelFaceKind::Plane {
                        normal: nm,
                        offset_m: dm,
                    },
                ) => Some((*normal, *offset_m, *nm, *dm)),
                _ => None,
            },
        )
        .collect();
    // Best-conditioned plane triple -> three virtual feature points -> the paper's construction.
    let mut best: Option<(f64, [usize; 3])> = None;
    for i in 0..planes.len() {
        for j in (i + 1)..planes.len() {
            for k in (j + 1)..planes.len() {
                let det = Matrix3::from_columns(&[planes[i].0, planes[j].0, planes[k].0])
                    .determinant()
                    .abs();
                let detm = Matrix3::from_columns(&[planes[i].2, planes[j].2, planes[k].2])
                    .determinant()
                    .abs();
                let q = det.min(detm);
                if best.is_none_or(|(b, _)| q > b) {
                    best = Some((q, [i, j, k]));
                }
            }
        }
    }
    if let Some((q, [i, j, k])) = best {
        // |det| of three unit normals: 1 for a box corner, 0 when they share a direction.
        if q > 0.15 {
            let pts =
                |a: usize, b: usize, c: usize, scene_side: bool| -> Option<[Point3<f64>; 3]> {
                    let sel = |x: usize| {
                        if scene_side {
                            (planes[x].0, planes[x].1)
                        } else {
                            (planes[x].2, planes[x].3)
                        }
                    };
                    let (na, da) = sel(a);
                    let (nb, db) = sel(b);
                    let (nc, dc) = sel(c);
                    let m = Matrix3::from_rows(&[na.transpose(), nb.transpose(), nc.transpose()]);
                    let v = m.try_inverse()? * Vector3::new(da, db, dc);
                    let e1 = na.cross(&nb).try_normalize(1e-9)?;
                    let e2 = nb.cross(&nc).try_normalize(1e-9)?;
                    let p2 = Point3::from(v);
                    Some([p2 + e2, p2, p2 + e1])
                };
            if let (Some(r), Some(p)) = (pts(i, j, k, true), pts(i, j, k, false)) {
                let limits = ThreePointLimits {
                    min_separation_m: 1e-3,
                    min_angle_rad: sigmas.min_triangle_angle_rad,
                };
                if let Ok(pose) = pose_from_three_points(p, r, &limits) {
                    return Some((pose, true));
                }
            }
        }
    }
    // Wahba over directions (normals, axes sign-matched later by the refinement) and weak centroid
    // baselines.
    let mut b = Matrix3::zeros();
    let mut dirs = 0usize;
    for p in pairings {
        let s = &scene[p.scene];
        let f = &model.faces[p.face];
        match (&s.kind, &f.kind) {
            (SurfaceKind::Plane { normal, .. }, ModelFaceKind::Plane { normal: nm, .. }) => {
                b += normal * nm.transpose();
                dirs += 1;
            }
            (SurfaceKind::Cylinder { axis, .. }, ModelFaceKind::Cylinder { axis: am, .. }) => {
                b += axis * am.transpose() * 0.5;
                dirs += 1;
            }
            _ => {}
        }
    }
    // Two planar strips of one tube: the cross product of their normals lies along its axis.
    for (x, p) in pairings.iter().enumerate() {
        for q in &pairings[x + 1..] {
            if let (
                SurfaceKind::Plane { normal: n1, .. },
                SurfaceKind::Plane { normal: n2, .. },
                ModelFaceKind::Cylinder { axis: am, .. },
            ) = (
                &scene[p.scene].kind,
                &scene[q.scene].kind,
                &model.faces[p.face].kind,
            ) && p.face == q.face
                && let Some(axis) = n1.cross(n2).try_normalize(0.3)
            {
                b += axis * am.transpose() * 0.5;
                dirs += 1;
            }
        }
    }
    for (x, p) in pairings.iter().enumerate() {
        for q in &pairings[x + 1..] {
            let ds = scene[p.scene].centroid - scene[q.scene].centroid;
            let dm = model.faces[p.face].centroid - model.faces[q.face].centroid;
            let w = 0.1
                / (model.faces[p.face].radius_of_gyration_m
                    + model.faces[q.face].radius_of_gyration_m
                    + 0.1);
            b += ds * dm.transpose() * w;
        }
    }
    if dirs == 0 {
        return None;
    }
    let rot = crate::three_point::nearest_rotation(&b);
    let rot = UnitQuaternion::from_rotation_matrix(&rot);
    let t = translation_lsq(scene, model, pairings, &rot)?;
    Some((Isometry3::from_parts(Translation3::from(t), rot), false))
}

/// Least-squares translation for a fixed rotation (planes, axes, centres, weak centroids).
fn translation_lsq(
    scene: &[SceneSurface],
    model: &MatchModel,
    pairings: &[Pairing],
    rot: &UnitQuaternion<f64>,
) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for p in pairings {
        let s = &scene[p.scene];
        let f = &model.faces[p.face];
        let cen = rot * f.centroid;
        let w_weak = 1.0 / (f.radius_of_gyration_m.powi(2) + 0.01);
        a += Matrix3::identity() * w_weak;
        rhs += (s.centroid - cen) * w_weak;
        match (&s.kind, &f.kind) {
            (
                SurfaceKind::Plane { normal, offset_m },
                ModelFaceKind::Plane { offset_m: dm, .. },
            ) => {
                let w = 1.0e4;
                a += normal * normal.transpose() * w;
                rhs += normal * ((offset_m - dm) * w);
            }
            (SurfaceKind::Cylinder { axis, point, .. }, ModelFaceKind::Cylinder { center, .. }) => {
                let p_perp = Matrix3::identity() - axis * axis.transpose();
                let w = 1.0e4;
                a += p_perp * w;
                rhs += p_perp * (point.coords - (rot * center).coords) * w;
            }
            (
                SurfaceKind::Plane { normal, .. },
                ModelFaceKind::Cylinder {
                    axis: am,
                    center,
                    radius_m,
                    ..
                },
            ) => {
                // A planar strip of a tube: the axis lies `radius` behind the strip's centroid.
                let ax = rot * am;
                let p_perp = Matrix3::identity() - ax * ax.transpose();
                let w = 1.0e3;
                a += p_perp * w;
                rhs +=
                    p_perp * (s.centroid.coords - normal * *radius_m - (rot * center).coords) * w;
            }
            (SurfaceKind::Sphere { center: cs, .. }, ModelFaceKind::Sphere { center, .. }) => {
                let w = 1.0e4;
                a += Matrix3::identity() * w;
                rhs += (cs.coords - (rot * center).coords) * w;
            }
            _ => {}
        }
    }
    a.try_inverse().map(|inv| inv * rhs)
}

/// Whitened residuals of a pose against the pairings (see the module documentation).
pub fn residuals(
    scene: &[SceneSurface],
    model: &MatchModel,
    pairings: &[Pairing],
    sigmas: &FitSigmas,
    pose: &Isometry3<f64>,
    out: &mut Vec<f64>,
) {
    out.clear();
    let r = pose.rotation;
    let t = pose.translation.vector;
    for p in pairings {
        let s = &scene[p.scene];
        let f = &model.faces[p.face];
        let sn = s.normal_sigma_rad.max(sigmas.min_normal_sigma_rad);
        let sd = s.offset_sigma_m.max(sigmas.min_offset_sigma_m);
        let cen = pose * f.centroid;
        let weak = f.radius_of_gyration_m.max(0.05);
        match (&s.kind, &f.kind) {
            (
                SurfaceKind::Plane { normal, .. },
                ModelFaceKind::Plane {
                    normal: nm,
                    offset_m: dm,
                },
            ) => {
                let n_pred = r * nm;
                let c = normal.cross(&n_pred) / sn;
                out.extend_from_slice(&[c.x, c.y, c.z]);
                out.push((n_pred.dot(&s.centroid.coords) - (dm + n_pred.dot(&t))) / sd);
                // Weak in-plane centroid prior.
                let d = s.centroid - cen;
                let d = d - n_pred * n_pred.dot(&d);
                out.extend_from_slice(&[d.x / weak, d.y / weak, d.z / weak]);
            }
            (
                SurfaceKind::Cylinder { axis, point, .. },
                ModelFaceKind::Cylinder {
                    axis: am,
                    center,
                    length_m,
                    ..
                },
            ) => {
                let mut a_pred = r * am;
                if a_pred.dot(axis) < 0.0 {
                    a_pred = -a_pred;
                }
                let c = axis.cross(&a_pred) / sn;
                out.extend_from_slice(&[c.x, c.y, c.z]);
                let d = point - (pose * center);
                let perp = d - a_pred * a_pred.dot(&d);
                out.extend_from_slice(&[perp.x / sd, perp.y / sd, perp.z / sd]);
                let along = a_pred.dot(&(s.centroid - cen));
                out.push(along / (length_m / 12f64.sqrt()).max(0.05));
            }
            (
                SurfaceKind::Plane { normal, .. },
                ModelFaceKind::Cylinder {
                    axis: am,
                    center,
                    radius_m,
                    length_m,
                },
            ) => {
                // A planar strip of a tube: its normal is perpendicular to the axis, and the axis lies
                // `radius` behind its centroid (a chord plane lies inside the tube by the sagitta,
                // hence the looser sigma).
                let a_pred = r * am;
                out.push(normal.dot(&a_pred) / sn);
                let q = s.centroid - normal * *radius_m;
                let d = q - pose * center;
                let perp = d - a_pred * a_pred.dot(&d);
                let sc = sd.max(0.1 * radius_m);
                out.extend_from_slice(&[perp.x / sc, perp.y / sc, perp.z / sc]);
                let along = a_pred.dot(&(s.centroid - cen));
                out.push(along / (length_m / 12f64.sqrt()).max(0.05));
            }
            (SurfaceKind::Sphere { center: cs, .. }, ModelFaceKind::Sphere { center, .. }) => {
                let d = cs - pose * center;
                out.extend_from_slice(&[d.x / sd, d.y / sd, d.z / sd]);
            }
            _ => {
                let d = s.centroid - cen;
                out.extend_from_slice(&[d.x / weak, d.y / weak, d.z / weak]);
            }
        }
    }
}

/// Gauss–Newton on a residual function of the pose, numerical Jacobian (central differences).
/// Returns the refined pose, the information matrix `JᵀJ` at it and the final χ² and residual count.
pub fn gauss_newton(
    mut pose: Isometry3<f64>,
    iterations: usize,
    mut f: impl FnMut(&Isometry3<f64>, &mut Vec<f64>),
) -> (Isometry3<f64>, Matrix6<f64>, f64, usize) {
    let mut r0 = Vec::new();
    let mut rp = Vec::new();
    let mut rm = Vec::new();
    let mut info = Matrix6::zeros();
    let mut chi2 = f64::INFINITY;
    for it in 0..=iterations {
        f(&pose, &mut r0);
        let m = r0.len();
        let new_chi2: f64 = r0.iter().map(|x| x * x).sum();
        if m == 0 {
            return (pose, Matrix6::zeros(), 0.0, 0);
        }
        let mut jac = DMatrix::zeros(m, 6);
        for k in 0..6 {
            let h = if k < 3 { 1e-6 } else { 1e-7 };
            let mut d = Vector6::zeros();
            d[k] = h;
            f(&perturb(&pose, &d), &mut rp);
            d[k] = -h;
            f(&perturb(&pose, &d), &mut rm);
            for i in 0..m.min(rp.len()).min(rm.len()) {
                jac[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let jt = jac.transpose();
        let h = &jt * &jac;
        info = Matrix6::from_iterator(h.iter().copied());
        chi2 = new_chi2;
        if it == iterations {
            break;
        }
        let g = &jt * DVector::from_vec(r0.clone());
        // Levenberg damping keeps rank-deficient problems (symmetric axes) bounded.
        let damped = h.clone() + DMatrix::identity(6, 6) * (1e-9 * h.trace().max(1e-12));
        let Some(step) = damped.lu().solve(&(-g)) else {
            break;
        };
        let step = Vector6::from_iterator(step.iter().copied());
        pose = perturb(&pose, &step);
        if step.norm() < 1e-10 {
            f(&pose, &mut r0);
            chi2 = r0.iter().map(|x| x * x).sum();
            break;
        }
    }
    let m = r0.len();
    (pose, info, chi2, m)
}

/// Invert an information matrix into a covariance, regularising unobservable directions with a large
/// variance instead of failing (`max_variance` per axis).
pub fn covariance_from_information(info: &Matrix6<f64>, max_variance: f64) -> Matrix6<f64> {
    let sym = (info + info.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let mut cov = Matrix6::zeros();
    for k in 0..6 {
        let lam = eig.eigenvalues[k];
        let var = if lam > 1.0 / max_variance {
            1.0 / lam
        } else {
            max_variance
        };
        let v = eig.eigenvectors.column(k);
        cov += v * v.transpose() * var;
    }
    (cov + cov.transpose()) * 0.5
}

/// Initial pose plus least-squares refinement over the pairings.
pub fn fit_pose(
    scene: &[SceneSurface],
    model: &MatchModel,
    pairings: &[Pairing],
    sigmas: &FitSigmas,
    iterations: usize,
    seed: Option<Isometry3<f64>>,
) -> Option<PoseFit> {
    let (init, from_three_points) = match seed {
        Some(p) => (p, false),
        None => initial_pose(scene, model, pairings, sigmas)?,
    };
    let (pose, info, chi2, m) = gauss_newton(init, iterations, |p, out| {
        residuals(scene, model, pairings, sigmas, p, out)
    });
    let dof = m.saturating_sub(6).max(1);
    let scale = (chi2 / dof as f64).max(1.0);
    let covariance = covariance_from_information(&info, 1e4) * scale;
    if !pose.translation.vector.iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(PoseFit {
        pose,
        covariance,
        chi2,
        dof,
        from_three_points,
    })
}

/// Rotation angle between two poses [rad].
pub fn rotation_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation)
}
