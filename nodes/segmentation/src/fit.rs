//! Surface fits of variable order (Besl and Jain, cited in the paper's section 4): plane, then
//! cylinder, then sphere, then a general quadric (cones, paraboloids such as a dish antenna,
//! ellipsoids, hyperboloids), each a weighted least-squares fit whose weights and covariance
//! come from the per-pixel range-noise model.
//!
//! The noise of a point is along its ray (the scanner's angles are exact), so the predicted
//! point-to-surface sigma of pixel i is `sigma_perp = sqrt((sigma_r * |n . ray|)^2 + floor^2)`.
//! A model is accepted when its RMS residual is within `model_accept_factor` of the RMS of
//! `sigma_perp`. Covariances are the inverse information matrix, inflated by the reduced
//! chi-square when it exceeds 1.

use nalgebra::{DMatrix, Matrix3, Matrix4, SMatrix, SVector, Vector3};

/// Geometric surface model in the common frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfaceModel {
    /// Points p with `normal . p = offset_m`; `normal` is unit and points towards the sensor.
    Plane {
        /// Unit normal, towards the sensor.
        normal: Vector3<f64>,
        /// Offset d [m].
        offset_m: f64,
    },
    /// Cylinder with unit `axis` through `point` (the axis point nearest the centroid).
    Cylinder {
        /// Unit axis direction.
        axis: Vector3<f64>,
        /// Point on the axis nearest the surface centroid [m].
        point: Vector3<f64>,
        /// Radius [m].
        radius_m: f64,
    },
    /// Sphere.
    Sphere {
        /// Centre [m].
        center: Vector3<f64>,
        /// Radius [m].
        radius_m: f64,
    },
    /// General quadric: points x with q(u) = 0, u = (x - center) / scale_m, where
    /// q(u) = a u0^2 + b u1^2 + c u2^2 + d u0 u1 + e u1 u2 + f u0 u2 + g u0 + h u1 + i u2 + j
    /// and `coefficients` = [a, b, c, d, e, f, g, h, i, j] (unit norm). The normalised
    /// coordinates keep the fit well conditioned; [`SurfaceModel::parameters`] gives the same
    /// surface in the frame's own coordinates. The sign is chosen so that the gradient (the
    /// normal side) faces the sensor at the fitted points.
    Quadric {
        /// Unit coefficient vector in normalised coordinates.
        coefficients: [f64; 10],
        /// Centre of the normalised coordinates (the fitted points' centroid) [m].
        center: Vector3<f64>,
        /// Scale of the normalised coordinates (the points' RMS spread) [m].
        scale_m: f64,
    },
}

/// q(u) and its gradient with respect to u for quadric coefficients `k` (layout of
/// [`SurfaceModel::Quadric`]).
#[inline]
fn quadric_value_gradient(k: &[f64; 10], u: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let (x, y, z) = (u.x, u.y, u.z);
    let q = k[0] * x * x
        + k[1] * y * y
        + k[2] * z * z
        + k[3] * x * y
        + k[4] * y * z
        + k[5] * x * z
        + k[6] * x
        + k[7] * y
        + k[8] * z
        + k[9];
    let g = Vector3::new(
        2.0 * k[0] * x + k[3] * y + k[5] * z + k[6],
        2.0 * k[1] * y + k[3] * x + k[4] * z + k[7],
        2.0 * k[2] * z + k[4] * y + k[5] * x + k[8],
    );
    (q, g)
}

/// The monomials of q at u (the design vector: q = z . k).
#[inline]
fn quadric_monomials(u: &Vector3<f64>) -> SVector<f64, 10> {
    let (x, y, z) = (u.x, u.y, u.z);
    SVector::<f64, 10>::from([x * x, y * y, z * z, x * y, y * z, x * z, x, y, z, 1.0])
}

/// The derivatives of the monomials with respect to u0, u1, u2 (columns).
#[inline]
fn quadric_monomial_gradients(u: &Vector3<f64>) -> SMatrix<f64, 10, 3> {
    let (x, y, z) = (u.x, u.y, u.z);
    #[rustfmt::skip]
    let m = SMatrix::<f64, 10, 3>::from_row_slice(&[
        2.0 * x, 0.0, 0.0,
        0.0, 2.0 * y, 0.0,
        0.0, 0.0, 2.0 * z,
        y, x, 0.0,
        0.0, z, y,
        z, 0.0, x,
        1.0, 0.0, 0.0,
        0.0, 1.0, 0.0,
        0.0, 0.0, 1.0,
        0.0, 0.0, 0.0,
    ]);
    m
}

impl SurfaceModel {
    /// Signed distance of `x` from the surface [m]: positive on the normal side (towards the
    /// sensor for planes, outside for cylinders and spheres).
    pub fn distance(&self, x: &Vector3<f64>) -> f64 {
        match *self {
            SurfaceModel::Plane { normal, offset_m } => normal.dot(x) - offset_m,
            SurfaceModel::Cylinder {
                axis,
                point,
                radius_m,
            } => {
                let w = x - point;
                (w - axis * w.dot(&axis)).norm() - radius_m
            }
            SurfaceModel::Sphere { center, radius_m } => (x - center).norm() - radius_m,
            SurfaceModel::Quadric {
                coefficients,
                center,
                scale_m,
            } => {
                // First-order (Sampson) distance, exact to O(d^2 / curvature radius): the
                // points are millimetres from surfaces curved over decimetres.
                let (q, g) = quadric_value_gradient(&coefficients, &((x - center) / scale_m));
                scale_m * q / g.norm().max(1e-300)
            }
        }
    }

    /// Unit outward normal of the surface at (the projection of) `x`.
    pub fn normal_at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        match *self {
            SurfaceModel::Plane { normal, .. } => normal,
            SurfaceModel::Cylinder { axis, point, .. } => {
                let w = x - point;
                (w - axis * w.dot(&axis))
                    .try_normalize(1e-12)
                    .unwrap_or_else(|| any_perpendicular(&axis))
            }
            SurfaceModel::Sphere { center, .. } => {
                (x - center).try_normalize(1e-12).unwrap_or_else(Vector3::z)
            }
            SurfaceModel::Quadric {
                coefficients,
                center,
                scale_m,
            } => {
                let p = self.project(x);
                let (_, g) = quadric_value_gradient(&coefficients, &((p - center) / scale_m));
                g.try_normalize(1e-300).unwrap_or_else(Vector3::z)
            }
        }
    }

    /// Closest point of the surface to `x`.
    pub fn project(&self, x: &Vector3<f64>) -> Vector3<f64> {
        match *self {
            SurfaceModel::Quadric {
                coefficients,
                center,
                scale_m,
            } => {
                // Newton steps along the gradient (each squares the relative error).
                let mut p = *x;
                for _ in 0..3 {
                    let (q, g) = quadric_value_gradient(&coefficients, &((p - center) / scale_m));
                    let g2 = g.norm_squared();
                    if !(g2 > 0.0 && g2.is_finite()) {
                        break;
                    }
                    p -= g * (scale_m * q / g2);
                }
                p
            }
            _ => x - self.normal_at(x) * self.distance(x),
        }
    }

    /// Parameter vector in the layout of `Surface.msg`.
    pub fn parameters(&self) -> Vec<f64> {
        match *self {
            SurfaceModel::Plane {
                normal: n,
                offset_m,
            } => vec![n.x, n.y, n.z, offset_m],
            SurfaceModel::Cylinder {
                axis: a,
                point: p,
                radius_m,
            } => vec![a.x, a.y, a.z, p.x, p.y, p.z, radius_m],
            SurfaceModel::Sphere {
                center: c,
                radius_m,
            } => vec![c.x, c.y, c.z, radius_m],
            SurfaceModel::Quadric {
                coefficients,
                center,
                scale_m,
            } => {
                let w = quadric_to_frame(&center, scale_m) * SVector::<f64, 10>::from(coefficients);
                let n = w.norm();
                w.iter().map(|v| v / n).collect()
            }
        }
    }

    /// Number of free parameters (plane 3, sphere 4, cylinder 5, quadric 9).
    pub fn dof(&self) -> usize {
        match self {
            SurfaceModel::Plane { .. } => 3,
            SurfaceModel::Sphere { .. } => 4,
            SurfaceModel::Cylinder { .. } => 5,
            SurfaceModel::Quadric { .. } => 9,
        }
    }
}

/// The linear map from quadric coefficients in normalised coordinates u = (x - center) / s to
/// the coefficients of the same surface in x (both in the layout of `Surface.msg`).
fn quadric_to_frame(center: &Vector3<f64>, s: f64) -> SMatrix<f64, 10, 10> {
    let mut t = SMatrix::<f64, 10, 10>::zeros();
    let s2 = 1.0 / (s * s);
    // Quadratic part: A = A' / s^2.
    for k in 0..6 {
        t[(k, k)] = s2;
    }
    // q = (x-c)^T A' (x-c) / s^2 + b'.(x-c) / s + j'. Linear part: -2 A' c / s^2 + b' / s;
    // A' = [[a, d/2, f/2], [d/2, b, e/2], [f/2, e/2, c]] in terms of k[0..6].
    let c = center;
    // Row g (x): -2 (a cx + d/2 cy + f/2 cz) / s^2 + g / s.
    t[(6, 0)] = -2.0 * c.x * s2;
    t[(6, 3)] = -c.y * s2;
    t[(6, 5)] = -c.z * s2;
    t[(6, 6)] = 1.0 / s;
    // Row h (y): -2 (d/2 cx + b cy + e/2 cz) / s^2 + h / s.
    t[(7, 3)] = -c.x * s2;
    t[(7, 1)] = -2.0 * c.y * s2;
    t[(7, 4)] = -c.z * s2;
    t[(7, 7)] = 1.0 / s;
    // Row i (z): -2 (f/2 cx + e/2 cy + c cz) / s^2 + i / s.
    t[(8, 5)] = -c.x * s2;
    t[(8, 4)] = -c.y * s2;
    t[(8, 2)] = -2.0 * c.z * s2;
    t[(8, 8)] = 1.0 / s;
    // Constant: c^T A' c / s^2 - b'.c / s + j'.
    t[(9, 0)] = c.x * c.x * s2;
    t[(9, 1)] = c.y * c.y * s2;
    t[(9, 2)] = c.z * c.z * s2;
    t[(9, 3)] = c.x * c.y * s2;
    t[(9, 4)] = c.y * c.z * s2;
    t[(9, 5)] = c.x * c.z * s2;
    t[(9, 6)] = -c.x / s;
    t[(9, 7)] = -c.y / s;
    t[(9, 8)] = -c.z / s;
    t[(9, 9)] = 1.0;
    t
}

/// A fitted surface model with its covariance and residual statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceFit {
    /// The model.
    pub model: SurfaceModel,
    /// Covariance of [`SurfaceModel::parameters`] (square, same order).
    pub covariance: DMatrix<f64>,
    /// RMS of the point-to-surface residual [m].
    pub rms_m: f64,
    /// RMS of the predicted point-to-surface sigma [m].
    pub expected_rms_m: f64,
    /// Points used.
    pub points: usize,
}

impl SurfaceFit {
    /// True when the residual is explained by the noise model within `factor`.
    pub fn accepted(&self, factor: f64) -> bool {
        self.rms_m <= factor * self.expected_rms_m
    }
}

/// Points of one region with their rays and range sigmas.
#[derive(Clone, Copy, Debug)]
pub struct FitData<'a> {
    /// Points [m].
    pub points: &'a [Vector3<f64>],
    /// Unit rays of the points.
    pub rays: &'a [Vector3<f64>],
    /// Range sigma of each point [m].
    pub sigmas: &'a [f64],
    /// Floor added to every point-to-surface sigma [m].
    pub floor_m: f64,
}

impl FitData<'_> {
    #[inline]
    fn var_perp(&self, i: usize, n: &Vector3<f64>) -> f64 {
        let c = n.dot(&self.rays[i]);
        let s = self.sigmas[i] * c;
        (s * s + self.floor_m * self.floor_m).max(1e-18)
    }

    fn stats(&self, model: &SurfaceModel) -> (f64, f64, f64) {
        let (mut r2, mut e2, mut chi2) = (0.0, 0.0, 0.0);
        for (i, x) in self.points.iter().enumerate() {
            let r = model.distance(x);
            let v = self.var_perp(i, &model.normal_at(x));
            r2 += r * r;
            e2 += v;
            chi2 += r * r / v;
        }
        let n = self.points.len().max(1) as f64;
        ((r2 / n).sqrt(), (e2 / n).sqrt(), chi2)
    }
}

/// A unit vector perpendicular to `a`.
pub fn any_perpendicular(a: &Vector3<f64>) -> Vector3<f64> {
    let t = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    a.cross(&t).normalize()
}

fn basis(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let b1 = any_perpendicular(a);
    (b1, a.cross(&b1))
}

fn centroid(points: &[Vector3<f64>]) -> Vector3<f64> {
    points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64
}

/// Weighted total-least-squares plane with the covariance of `[nx, ny, nz, d]` (rank 3: the
/// normal varies in its tangent plane). `None` with fewer than 3 points or collinear points.
pub fn fit_plane(data: &FitData) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 3 {
        return None;
    }
    let mut normal: Option<Vector3<f64>> = None;
    let mut c = Vector3::zeros();
    let mut evecs = Matrix3::identity();
    for _ in 0..2 {
        let mut sw = 0.0;
        let mut sc = Vector3::zeros();
        for (i, x) in data.points.iter().enumerate() {
            let w = match normal {
                Some(n) => 1.0 / data.var_perp(i, &n),
                None => {
                    1.0 / (data.sigmas[i] * data.sigmas[i] + data.floor_m * data.floor_m).max(1e-18)
                }
            };
            sw += w;
            sc += x * w;
        }
        c = sc / sw;
        let mut s = Matrix3::zeros();
        for (i, x) in data.points.iter().enumerate() {
            let w = match normal {
                Some(n) => 1.0 / data.var_perp(i, &n),
                None => {
                    1.0 / (data.sigmas[i] * data.sigmas[i] + data.floor_m * data.floor_m).max(1e-18)
                }
            };
            let d = x - c;
            s += d * d.transpose() * w;
        }
        let eig = s.symmetric_eigen();
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        if eig.eigenvalues[idx[1]] <= 1e-12 * eig.eigenvalues[idx[0]].max(1e-300) {
            return None;
        }
        let mut n = eig.eigenvectors.column(idx[2]).into_owned();
        if n.dot(&c) > 0.0 {
            n = -n;
        }
        let e1 = eig.eigenvectors.column(idx[0]).into_owned();
        let e2 = n.cross(&e1);
        evecs = Matrix3::from_columns(&[e1, e2, n]);
        normal = Some(n);
    }
    let n = normal?;
    let d = n.dot(&c);
    let model = SurfaceModel::Plane {
        normal: n,
        offset_m: d,
    };
    let (e1, e2) = (evecs.column(0).into_owned(), evecs.column(1).into_owned());
    // Information of (alpha, beta, d') with residual n.(x - c) + alpha e1.(x-c) + beta e2.(x-c) - d'.
    let mut info = Matrix3::zeros();
    for (i, x) in data.points.iter().enumerate() {
        let w = 1.0 / data.var_perp(i, &n);
        let dx = x - c;
        let j = Vector3::new(e1.dot(&dx), e2.dot(&dx), -1.0);
        info += j * j.transpose() * w;
    }
    let cov3 = info.try_inverse()?;
    let (rms, exp, chi2) = data.stats(&model);
    let scale = (chi2 / (n_pts as f64 - 3.0).max(1.0)).max(1.0);
    // Map to [n, d]: n = n0 + alpha e1 + beta e2, d = d' + (alpha e1 + beta e2) . c.
    let mut t = SMatrix::<f64, 4, 3>::zeros();
    for k in 0..3 {
        t[(k, 0)] = e1[k];
        t[(k, 1)] = e2[k];
    }
    t[(3, 0)] = e1.dot(&c);
    t[(3, 1)] = e2.dot(&c);
    t[(3, 2)] = 1.0;
    let cov4: Matrix4<f64> = t * cov3 * t.transpose() * scale;
    Some(SurfaceFit {
        model,
        covariance: DMatrix::from_iterator(4, 4, cov4.iter().copied()),
        rms_m: rms,
        expected_rms_m: exp,
        points: n_pts,
    })
}

/// Levenberg-Marquardt stops when a step lowers the weighted cost by less than this fraction,
/// or when its linear model predicts no more than that.
const LM_RELATIVE_TOLERANCE: f64 = 1e-10;

/// The decrease of the weighted cost `sum w r^2` that the linearisation predicts for `step`:
/// `-(2 J^T W r . step + step^T J^T W J step)`.
#[inline]
fn predicted_decrease<const K: usize>(
    jtj: &SMatrix<f64, K, K>,
    jtr: &SVector<f64, K>,
    step: &SVector<f64, K>,
) -> f64 {
    -(2.0 * jtr.dot(step) + step.dot(&(jtj * step)))
}

/// Adds `w j j^T` to the upper triangle of `m` (each entry `(j_a j_b) w`, as in the full outer
/// product; [`mirror_upper`] completes the matrix).
#[inline(always)]
fn add_outer_upper<const K: usize>(m: &mut SMatrix<f64, K, K>, j: &SVector<f64, K>, w: f64) {
    for b in 0..K {
        for a in 0..=b {
            m[(a, b)] += j[a] * j[b] * w;
        }
    }
}

/// Copies the upper triangle of `m` to the lower one.
#[inline(always)]
fn mirror_upper<const K: usize>(m: &mut SMatrix<f64, K, K>) {
    for b in 0..K {
        for a in b + 1..K {
            m[(a, b)] = m[(b, a)];
        }
    }
}

/// Damped Gauss-Newton over K local parameters; `linearize` returns (residual, Jacobian, weight)
/// per point at the current model, `update` applies a step. Returns the final model and the
/// information (normal matrix) at it.
///
/// # Performance
/// One pass over the points per candidate step: its cost and normal equations together (most
/// candidates are taken; the normal equations of a rejected one are wasted), the symmetric
/// normal matrix accumulated in its upper triangle.
fn levenberg_marquardt<const K: usize, M: Copy>(
    data: &FitData,
    mut model: M,
    iterations: u32,
    linearize: impl Fn(&M, &Vector3<f64>, usize) -> (f64, SVector<f64, K>, f64),
    update: impl Fn(&M, &SVector<f64, K>) -> Option<M>,
) -> Option<(M, SMatrix<f64, K, K>)> {
    // Weighted cost and normal equations at a model.
    let eval = |m: &M| -> (f64, SMatrix<f64, K, K>, SVector<f64, K>) {
        let mut c = 0.0;
        let mut jtj = SMatrix::<f64, K, K>::zeros();
        let mut jtr = SVector::<f64, K>::zeros();
        for (i, x) in data.points.iter().enumerate() {
            let (r, j, w) = linearize(m, x, i);
            add_outer_upper(&mut jtj, &j, w);
            jtr += j * (w * r);
            c += w * r * r;
        }
        mirror_upper(&mut jtj);
        (c, jtj, jtr)
    };
    let (mut c, mut jtj, mut jtr) = eval(&model);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for k in 0..K {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = -chol.solve(&jtr);
            if predicted_decrease(&jtj, &jtr, &step) <= LM_RELATIVE_TOLERANCE * c {
                // Converged: the step cannot lower the cost by the tolerance (evaluating it, and
                // the ten larger dampings after a rejection by rounding, would be wasted).
                break;
            }
            let Some(candidate) = update(&model, &step) else {
                lambda *= 10.0;
                continue;
            };
            let (c2, jtj2, jtr2) = eval(&candidate);
            if c2.is_finite() && c2 <= c {
                let rel = (c - c2) / c.max(1e-300);
                model = candidate;
                c = c2;
                (jtj, jtr) = (jtj2, jtr2);
                lambda = (lambda * 0.3).max(1e-9);
                improved = rel > LM_RELATIVE_TOLERANCE;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Some((model, jtj))
}

#[derive(Clone, Copy)]
struct Cyl {
    a: Vector3<f64>,
    p: Vector3<f64>,
    r: f64,
    /// `basis(a)`, kept with the axis (not recomputed per point).
    b1: Vector3<f64>,
    b2: Vector3<f64>,
}

impl Cyl {
    fn new(a: Vector3<f64>, p: Vector3<f64>, r: f64) -> Cyl {
        let (b1, b2) = basis(&a);
        Cyl { a, p, r, b1, b2 }
    }
}

/// Cylinder fit: axis from the local normals (the normals of a cylinder are perpendicular to
/// its axis), radius and axis point from a circle fit in the perpendicular plane, then weighted
/// Levenberg-Marquardt on the geometric distance. `None` when ill-posed or the radius exceeds
/// `max_radius_m`.
pub fn fit_cylinder(
    data: &FitData,
    local_normals: &[Vector3<f64>],
    max_radius_m: f64,
    iterations: u32,
) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 8 {
        return None;
    }
    let mut m = Matrix3::zeros();
    for nrm in local_normals {
        m += nrm * nrm.transpose();
    }
    let eig = m.symmetric_eigen();
    let imin = eig.eigenvalues.imin();
    let a0 = eig
        .eigenvectors
        .column(imin)
        .into_owned()
        .try_normalize(1e-12)?;
    let c = centroid(data.points);
    let (b1, b2) = basis(&a0);
    // Kasa circle fit on centred 2D coordinates.
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for x in data.points {
        let d = x - c;
        let (u, v) = (d.dot(&b1), d.dot(&b2));
        let row = Vector3::new(u, v, 1.0);
        ata += row * row.transpose();
        atb += row * -(u * u + v * v);
    }
    let sol = ata.cholesky()?.solve(&atb);
    let (cu, cv) = (-sol.x / 2.0, -sol.y / 2.0);
    let r2 = cu * cu + cv * cv - sol.z;
    if r2 <= 0.0 {
        return None;
    }
    let p0 = c + b1 * cu + b2 * cv;
    refine_cylinder(data, a0, p0, r2.sqrt(), max_radius_m, iterations)
}

/// [`fit_cylinder`] started from a given cylinder (axis `a0` through `p0`, radius `r0`), for
/// instance the fit of a subsample: weighted Levenberg-Marquardt on the geometric distance,
/// covariance at the solution. `None` when ill-posed or the radius exceeds `max_radius_m`.
pub fn refine_cylinder(
    data: &FitData,
    a0: Vector3<f64>,
    p0: Vector3<f64>,
    r0: f64,
    max_radius_m: f64,
    iterations: u32,
) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 8 || !(r0.is_finite() && r0 > 0.0) {
        return None;
    }
    let a0 = a0.try_normalize(1e-12)?;
    let c = centroid(data.points);
    let init = Cyl::new(a0, p0, r0);
    let recentre = |cy: Cyl| Cyl {
        p: cy.p + cy.a * (c - cy.p).dot(&cy.a),
        ..cy
    };
    let (cyl, _) = levenberg_marquardt::<5, Cyl>(
        data,
        recentre(init),
        iterations,
        |cy, x, i| {
            let (b1, b2) = (cy.b1, cy.b2);
            let w = x - cy.p;
            let t = w.dot(&cy.a);
            let q = w - cy.a * t;
            let rho = q.norm().max(1e-12);
            let nq = q / rho;
            let j = SVector::<f64, 5>::from([
                -t * nq.dot(&b1),
                -t * nq.dot(&b2),
                -nq.dot(&b1),
                -nq.dot(&b2),
                -1.0,
            ]);
            (rho - cy.r, j, 1.0 / data.var_perp(i, &nq))
        },
        |cy, s| {
            let (b1, b2) = (cy.b1, cy.b2);
            let a = (cy.a + b1 * s[0] + b2 * s[1]).try_normalize(1e-12)?;
            let r = cy.r + s[4];
            (r > 0.0).then(|| recentre(Cyl::new(a, cy.p + b1 * s[2] + b2 * s[3], r)))
        },
    )?;
    if !(cyl.r.is_finite() && cyl.r <= max_radius_m) {
        return None;
    }
    // Information at the solution, in the basis of the final axis, and the residual statistics
    // (as `FitData::stats`) in the same pass.
    let (b1, b2) = basis(&cyl.a);
    let mut info = SMatrix::<f64, 5, 5>::zeros();
    let (mut r2, mut e2, mut chi2) = (0.0, 0.0, 0.0);
    for (i, x) in data.points.iter().enumerate() {
        let w = x - cyl.p;
        let t = w.dot(&cyl.a);
        let q = w - cyl.a * t;
        let norm = q.norm();
        let rho = norm.max(1e-12);
        let nq = q / rho;
        let j = SVector::<f64, 5>::from([
            -t * nq.dot(&b1),
            -t * nq.dot(&b2),
            -nq.dot(&b1),
            -nq.dot(&b2),
            -1.0,
        ]);
        let v = data.var_perp(i, &nq);
        for b in 0..5 {
            for a in 0..=b {
                info[(a, b)] += j[a] * j[b] / v;
            }
        }
        // `SurfaceModel::distance` and `normal_at` of the cylinder.
        let r = norm - cyl.r;
        let v_stats = if norm > 1e-12 {
            v
        } else {
            data.var_perp(i, &any_perpendicular(&cyl.a))
        };
        r2 += r * r;
        e2 += v_stats;
        chi2 += r * r / v_stats;
    }
    mirror_upper(&mut info);
    let cov5 = info.try_inverse()?;
    let model = SurfaceModel::Cylinder {
        axis: cyl.a,
        point: cyl.p,
        radius_m: cyl.r,
    };
    let n = n_pts as f64;
    let (rms, exp) = ((r2 / n).sqrt(), (e2 / n).sqrt());
    let scale = (chi2 / (n_pts as f64 - 5.0).max(1.0)).max(1.0);
    let mut t = SMatrix::<f64, 7, 5>::zeros();
    let cp = c - cyl.p;
    for k in 0..3 {
        t[(k, 0)] = b1[k];
        t[(k, 1)] = b2[k];
        t[(3 + k, 0)] = cp.dot(&b1) * cyl.a[k];
        t[(3 + k, 1)] = cp.dot(&b2) * cyl.a[k];
        t[(3 + k, 2)] = b1[k];
        t[(3 + k, 3)] = b2[k];
    }
    t[(6, 4)] = 1.0;
    let cov7 = t * cov5 * t.transpose() * scale;
    Some(SurfaceFit {
        model,
        covariance: DMatrix::from_iterator(7, 7, cov7.iter().copied()),
        rms_m: rms,
        expected_rms_m: exp,
        points: n_pts,
    })
}

/// Sphere fit: algebraic initial estimate, then weighted Levenberg-Marquardt on the geometric
/// distance. `None` when ill-posed or the radius exceeds `max_radius_m`.
pub fn fit_sphere(data: &FitData, max_radius_m: f64, iterations: u32) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 8 {
        return None;
    }
    let c0 = centroid(data.points);
    let mut ata = Matrix4::zeros();
    let mut atb = nalgebra::Vector4::zeros();
    for x in data.points {
        let d = x - c0;
        let row = nalgebra::Vector4::new(2.0 * d.x, 2.0 * d.y, 2.0 * d.z, 1.0);
        ata += row * row.transpose();
        atb += row * d.norm_squared();
    }
    let sol = ata.cholesky()?.solve(&atb);
    let centre = Vector3::new(sol.x, sol.y, sol.z);
    let r2 = sol.w + centre.norm_squared();
    if r2 <= 0.0 {
        return None;
    }
    refine_sphere(data, c0 + centre, r2.sqrt(), max_radius_m, iterations)
}

/// [`fit_sphere`] started from a given sphere (centre, radius), for instance the fit of a
/// subsample. `None` when ill-posed or the radius exceeds `max_radius_m`.
pub fn refine_sphere(
    data: &FitData,
    center: Vector3<f64>,
    radius_m: f64,
    max_radius_m: f64,
    iterations: u32,
) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 8 || !(radius_m.is_finite() && radius_m > 0.0) {
        return None;
    }
    let init = (center, radius_m);
    let lin = |m: &(Vector3<f64>, f64), x: &Vector3<f64>, i: usize| {
        let d = x - m.0;
        let dist = d.norm().max(1e-12);
        let u = d / dist;
        (
            dist - m.1,
            SVector::<f64, 4>::from([-u.x, -u.y, -u.z, -1.0]),
            1.0 / data.var_perp(i, &u),
        )
    };
    // The information returned is the one at the solution (the normal matrix of its `lin`).
    let (sph, info) =
        levenberg_marquardt::<4, (Vector3<f64>, f64)>(data, init, iterations, lin, |m, s| {
            let r = m.1 + s[3];
            (r > 0.0).then(|| (m.0 + Vector3::new(s[0], s[1], s[2]), r))
        })?;
    if !(sph.1.is_finite() && sph.1 <= max_radius_m) {
        return None;
    }
    let model = SurfaceModel::Sphere {
        center: sph.0,
        radius_m: sph.1,
    };
    let (rms, exp, chi2) = data.stats(&model);
    let scale = (chi2 / (n_pts as f64 - 4.0).max(1.0)).max(1.0);
    let cov = info.try_inverse()? * scale;
    Some(SurfaceFit {
        model,
        covariance: DMatrix::from_iterator(4, 4, cov.iter().copied()),
        rms_m: rms,
        expected_rms_m: exp,
        points: n_pts,
    })
}

/// A quadric is refused when the gradient norm at one of its points falls below this fraction
/// of the median over the points: the region then runs through (or next to) a singular point of
/// the quadric, the crease line of a plane pair (two faces joined across their edge, which a
/// quadric fits exactly) or a cone's apex, and is not one smooth surface. On a smooth patch the
/// gradient varies with the distance from the quadric's centre, by far less than 5x over a
/// visible patch (a dish 0.6 m in rim radius with f = 0.5 m: 1.3x; a cone frustum from 0.3 to
/// 1.0 m from its apex: 0.46 of the median at its narrow end).
pub const QUADRIC_MIN_GRADIENT_RATIO: f64 = 0.2;

/// A quadric is refused when the third largest |eigenvalue| of its homogeneous 4 x 4 matrix (in
/// the normalised coordinates of the fit) is below this fraction of the largest: the matrix has
/// rank 2, and the quadric is a pair of planes (two faces, parallel or meeting at an edge the
/// flat region does not reach, as the crease's roof pixels are not in it). Measured: such pairs
/// 3e-4-9e-4; a cone (rank 3) 0.62, a dish antenna 0.51.
pub const QUADRIC_MIN_RANK3_RATIO: f64 = 0.01;

/// Iteration bound of the quadric fit's eigen decompositions (a 9 x 9 or 4 x 4 converges in a
/// few dozen).
const EIGEN_MAX_ITERATIONS: usize = 10_000;

/// The third largest over the largest |eigenvalue| of the homogeneous matrix of quadric
/// coefficients `k` ([`SurfaceModel::Quadric`] layout): near 0 for a plane pair (rank 2).
pub fn quadric_rank3_ratio(k: &[f64; 10]) -> f64 {
    #[rustfmt::skip]
    let q = Matrix4::new(
        k[0], k[3] / 2.0, k[5] / 2.0, k[6] / 2.0,
        k[3] / 2.0, k[1], k[4] / 2.0, k[7] / 2.0,
        k[5] / 2.0, k[4] / 2.0, k[2], k[8] / 2.0,
        k[6] / 2.0, k[7] / 2.0, k[8] / 2.0, k[9],
    );
    let Some(eig) = q.try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS) else {
        return 0.0;
    };
    let mut ev: Vec<f64> = eig.eigenvalues.iter().map(|v| v.abs()).collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    if ev[0] > 0.0 { ev[2] / ev[0] } else { 0.0 }
}

/// The smallest radius of curvature [m] of a quadric at the surface point nearest `x`: the
/// inverse of the largest |principal curvature|, the eigenvalues of the Hessian projected on the
/// tangent plane over the gradient norm. Infinite for a flat point (or a non-quadric model).
pub fn quadric_curvature_radius_m(model: &SurfaceModel, x: &Vector3<f64>) -> f64 {
    let SurfaceModel::Quadric {
        coefficients: k,
        center,
        scale_m: s,
    } = *model
    else {
        return f64::INFINITY;
    };
    let p = model.project(x);
    let (_, g) = quadric_value_gradient(&k, &((p - center) / s));
    let gn = g.norm();
    if !(gn > 0.0 && gn.is_finite()) {
        return f64::INFINITY;
    }
    let n = g / gn;
    // Hessian of q in u; in x it is H / s^2 and the gradient g / s: curvature (t^T H t) / (s |g|).
    let h = Matrix3::new(
        2.0 * k[0],
        k[3],
        k[5],
        k[3],
        2.0 * k[1],
        k[4],
        k[5],
        k[4],
        2.0 * k[2],
    );
    let (t1, t2) = basis(&n);
    let (a, b, c) = (t1.dot(&(h * t1)), t1.dot(&(h * t2)), t2.dot(&(h * t2)));
    // Largest |eigenvalue| of [[a, b], [b, c]].
    let mean = 0.5 * (a + c);
    let half = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let kmax = (mean.abs() + half) / (s * gn);
    if kmax > 0.0 {
        1.0 / kmax
    } else {
        f64::INFINITY
    }
}

/// General quadric fit (the last order of the variable-order fits): Taubin's generalised
/// eigenvector estimate in normalised coordinates (it minimises the algebraic residual over the
/// gradient, a first-order geometric distance, and is free of the bias of the plain algebraic
/// fit), then weighted Levenberg-Marquardt on the first-order geometric distance. Estimates
/// whose RMS residual exceeds `max_rms_ratio` times the predicted are dropped without the
/// refinement (no model of this order fits). `None` when ill-posed, when the region meets a
/// singular point of the quadric ([`QUADRIC_MIN_GRADIENT_RATIO`]), when the quadric is a plane
/// pair ([`QUADRIC_MIN_RANK3_RATIO`]) or when it is flatter at the points' centroid than
/// `max_radius_m` in every direction ([`quadric_curvature_radius_m`]; as for cylinders and
/// spheres, such a surface is treated as planar pieces).
pub fn fit_quadric(
    data: &FitData,
    max_radius_m: f64,
    iterations: u32,
    max_rms_ratio: f64,
) -> Option<SurfaceFit> {
    let n_pts = data.points.len();
    if n_pts < 20 {
        return None;
    }
    let c = centroid(data.points);
    let s = (data
        .points
        .iter()
        .map(|x| (x - c).norm_squared())
        .sum::<f64>()
        / n_pts as f64)
        .sqrt();
    if !(s > 0.0 && s.is_finite()) {
        return None;
    }
    // Weighted sums of the monomials without the constant (z'), of z' z'^T, and of the
    // gradients' outer products (Taubin's normalisation matrix).
    let mut m = SMatrix::<f64, 9, 9>::zeros();
    let mut nn = SMatrix::<f64, 9, 9>::zeros();
    let mut zs = SVector::<f64, 9>::zeros();
    let mut ws = 0.0;
    for (i, x) in data.points.iter().enumerate() {
        let u = (x - c) / s;
        let w = 1.0 / (data.sigmas[i] * data.sigmas[i] + data.floor_m * data.floor_m).max(1e-18);
        let z = quadric_monomials(&u).fixed_rows::<9>(0).into_owned();
        add_outer_upper(&mut m, &z, w);
        zs += z * w;
        ws += w;
        let g = quadric_monomial_gradients(&u);
        for k in 0..3 {
            add_outer_upper(&mut nn, &g.fixed_view::<9, 1>(0, k).into_owned(), w);
        }
    }
    mirror_upper(&mut m);
    mirror_upper(&mut nn);
    // The constant is eliminated (j = -mean(z') . w): centred moments.
    let mc = m - zs * zs.transpose() / ws;
    let l = nn.cholesky()?.l();
    let linv = l.try_inverse()?;
    let cm = linv * mc * linv.transpose();
    let cm = (cm + cm.transpose()) * 0.5;
    // Bounded iterations: nalgebra's unbounded Jacobi-QR loop is known to hang on rare
    // matrices (dimforge/nalgebra#1025); no convergence is then no quadric.
    let eig = cm.try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)?;
    let y = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    let w9 = linv.transpose() * y;
    let j = -zs.dot(&w9) / ws;
    let mut v = SVector::<f64, 10>::zeros();
    v.fixed_rows_mut::<9>(0).copy_from(&w9);
    v[9] = j;
    let v = v.try_normalize(1e-300)?;
    let model = SurfaceModel::Quadric {
        coefficients: v.into(),
        center: c,
        scale_m: s,
    };
    let (rms, exp, _) = data.stats(&model);
    if !(rms.is_finite() && rms <= max_rms_ratio * exp) {
        return None;
    }
    refine_quadric(data, &model, max_radius_m, iterations)
}

/// [`fit_quadric`]'s refinement started from a given quadric (for instance the fit of a
/// subsample), in that quadric's normalised coordinates: weighted Levenberg-Marquardt on the
/// first-order geometric distance `s q(u) / |grad q(u)|`, over the ten coefficients (the step is
/// renormalised; the damping takes care of the scale, which the distance does not see). The
/// covariance is that of [`SurfaceModel::parameters`]. `None` when ill-posed, when the region
/// meets a singular point of the quadric, when the quadric is a plane pair or when its smallest
/// curvature radius at the centroid exceeds `max_radius_m`.
pub fn refine_quadric(
    data: &FitData,
    from: &SurfaceModel,
    max_radius_m: f64,
    iterations: u32,
) -> Option<SurfaceFit> {
    let SurfaceModel::Quadric {
        coefficients,
        center,
        scale_m: s,
    } = *from
    else {
        return None;
    };
    let n_pts = data.points.len();
    if n_pts < 20 || !(s > 0.0 && s.is_finite()) {
        return None;
    }
    let lin = |v: &SVector<f64, 10>, x: &Vector3<f64>, i: usize| {
        let u = (x - center) / s;
        let z = quadric_monomials(&u);
        let gm = quadric_monomial_gradients(&u);
        let g: Vector3<f64> = gm.transpose() * v;
        let q = z.dot(v);
        let gn = g.norm().max(1e-300);
        let jac = (z / gn - (gm * g) * (q / (gn * gn * gn))) * s;
        (s * q / gn, jac, 1.0 / data.var_perp(i, &(g / gn)))
    };
    let (v, info) = levenberg_marquardt::<10, SVector<f64, 10>>(
        data,
        SVector::from(coefficients),
        iterations,
        lin,
        |v, step| {
            let n = v + step;
            n.iter()
                .all(|c| c.is_finite())
                .then(|| n.try_normalize(1e-300))
                .flatten()
        },
    )?;
    // Gradients at the points: singular points, and the side of the sensor.
    let mut norms: Vec<f64> = Vec::with_capacity(n_pts);
    let mut facing = 0.0;
    let k: [f64; 10] = v.into();
    for (i, x) in data.points.iter().enumerate() {
        let (_, g) = quadric_value_gradient(&k, &((x - center) / s));
        norms.push(g.norm());
        facing += g.dot(&data.rays[i]);
    }
    let mid = norms.len() / 2;
    let median = *norms.select_nth_unstable_by(mid, f64::total_cmp).1;
    let least = norms.iter().copied().fold(f64::INFINITY, f64::min);
    if !(median > 0.0 && least >= QUADRIC_MIN_GRADIENT_RATIO * median)
        || quadric_rank3_ratio(&v.into()) < QUADRIC_MIN_RANK3_RATIO
    {
        return None;
    }
    // The gradient towards the sensor (against the rays).
    let v = if facing > 0.0 { -v } else { v };
    let model = SurfaceModel::Quadric {
        coefficients: v.into(),
        center,
        scale_m: s,
    };
    let radius = quadric_curvature_radius_m(&model, &centroid(data.points));
    if radius.is_nan() || radius > max_radius_m {
        return None;
    }
    let (rms, exp, chi2) = data.stats(&model);
    // The information does not see the scale (info v = 0): invert it on the unit sphere's
    // tangent space.
    let alpha = info.trace().max(1e-300) / 10.0;
    let p = SMatrix::<f64, 10, 10>::identity() - v * v.transpose();
    let inv = (info + v * v.transpose() * alpha).try_inverse()?;
    let scale = (chi2 / (n_pts as f64 - 9.0).max(1.0)).max(1.0);
    let cov_v = p * inv * p * scale;
    // To the frame's coefficients, normalised.
    let t = quadric_to_frame(&center, s);
    let wv = t * v;
    let wn = wv.norm();
    let u = wv / wn;
    let jn = (SMatrix::<f64, 10, 10>::identity() - u * u.transpose()) * t / wn;
    let cov = jn * cov_v * jn.transpose();
    Some(SurfaceFit {
        model,
        covariance: DMatrix::from_iterator(10, 10, cov.iter().copied()),
        rms_m: rms,
        expected_rms_m: exp,
        points: n_pts,
    })
}

/// Additive moments of a point set (relative to a fixed `origin`), enough to fit and judge a
/// plane in O(1) and to merge two sets by addition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    /// Number of points.
    pub n: f64,
    /// Sum of (x - origin).
    pub s: Vector3<f64>,
    /// Sum of (x - origin)(x - origin)^T.
    pub ss: Matrix3<f64>,
    /// Sum of sigma_r^2 ray ray^T (the predicted residual variance is n^T (rr / n) n).
    pub rr: Matrix3<f64>,
}

impl Default for Moments {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Moments {
    /// The moments of no point.
    pub const ZERO: Moments = Moments {
        n: 0.0,
        s: Vector3::new(0.0, 0.0, 0.0),
        ss: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        rr: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Adds one point `x` (already relative to the origin) with unit ray and range sigma.
    #[inline]
    pub fn add(&mut self, x: &Vector3<f64>, ray: &Vector3<f64>, sigma: f64) {
        self.n += 1.0;
        self.s += x;
        self.ss += x * x.transpose();
        self.rr += ray * ray.transpose() * (sigma * sigma);
    }

    /// Sum of two sets.
    pub fn merged(&self, o: &Moments) -> Moments {
        Moments {
            n: self.n + o.n,
            s: self.s + o.s,
            ss: self.ss + o.ss,
            rr: self.rr + o.rr,
        }
    }

    /// Unweighted plane (normal towards the sensor at `-origin`), its RMS residual and the RMS
    /// sigma the noise model predicts (floor included), or `None` if degenerate.
    pub fn plane(
        &self,
        origin: &Vector3<f64>,
        floor_m: f64,
    ) -> Option<(Vector3<f64>, f64, f64, f64)> {
        if self.n < 3.0 {
            return None;
        }
        let c = self.s / self.n;
        let cov = self.ss / self.n - c * c.transpose();
        let eig = cov.symmetric_eigen();
        let i = eig.eigenvalues.imin();
        let mut nrm = eig.eigenvectors.column(i).into_owned();
        let abs_c = c + origin;
        if nrm.dot(&abs_c) > 0.0 {
            nrm = -nrm;
        }
        let ms = eig.eigenvalues[i].max(0.0);
        let expected = (nrm.dot(&(self.rr * nrm)) / self.n + floor_m * floor_m).max(1e-18);
        Some((nrm, nrm.dot(&abs_c), ms.sqrt(), expected.sqrt()))
    }
}

/// [`Moments`] while they are summed: the upper triangles of the two symmetric matrices only
/// (16 sums, not 22; each entry the same products added in the same order as by
/// [`Moments::add`], so that [`MomentSum::moments`] equals the `Moments` of the same points bit
/// for bit).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct MomentSum {
    /// Number of points.
    n: f64,
    /// Sum of x.
    s: [f64; 3],
    /// Upper triangle of the sum of x x^T: (0,0), (0,1), (1,1), (0,2), (1,2), (2,2).
    ss: [f64; 6],
    /// The same of the sum of sigma_r^2 ray ray^T.
    rr: [f64; 6],
}

impl MomentSum {
    /// Adds one point `x` (already relative to the origin) with unit ray and range sigma.
    #[inline(always)]
    pub(crate) fn add(&mut self, x: &Vector3<f64>, ray: &Vector3<f64>, sigma: f64) {
        let s2 = sigma * sigma;
        self.n += 1.0;
        let (x0, x1, x2) = (x.x, x.y, x.z);
        let (r0, r1, r2) = (ray.x, ray.y, ray.z);
        self.s[0] += x0;
        self.s[1] += x1;
        self.s[2] += x2;
        let xx = [x0 * x0, x0 * x1, x1 * x1, x0 * x2, x1 * x2, x2 * x2];
        let rr = [r0 * r0, r0 * r1, r1 * r1, r0 * r2, r1 * r2, r2 * r2];
        for k in 0..6 {
            self.ss[k] += xx[k];
            self.rr[k] += rr[k] * s2;
        }
    }

    /// Adds the moments of another set (as [`Moments::merged`], entry by entry).
    #[inline]
    pub(crate) fn add_moments(&mut self, o: &Moments) {
        const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)];
        self.n += o.n;
        for k in 0..3 {
            self.s[k] += o.s[k];
        }
        for (k, &(a, b)) in UPPER.iter().enumerate() {
            self.ss[k] += o.ss[(a, b)];
            self.rr[k] += o.rr[(a, b)];
        }
    }

    /// The full moments (lower triangles mirrored).
    pub(crate) fn moments(&self) -> Moments {
        let sym = |u: &[f64; 6]| Matrix3::new(u[0], u[1], u[3], u[1], u[2], u[4], u[3], u[4], u[5]);
        Moments {
            n: self.n,
            s: Vector3::new(self.s[0], self.s[1], self.s[2]),
            ss: sym(&self.ss),
            rr: sym(&self.rr),
        }
    }
}

/// Weighted least-squares plane of the pixels `idx` of `points` (a [`crate::frame::Cloud`]'s
/// f32 images, the arithmetic in f64) in one pass: weights from the
/// noise model along the initial normal `n0` (`1 / ((sigma_r n0.ray)^2 + floor^2)`), the
/// covariance of `[nx, ny, nz, d]` from the information matrix (inflated by the reduced
/// chi-square when above 1), residual statistics from the unweighted moments `m` of the same
/// pixels. Equivalent to [`fit_plane`] with one reweighting, at a fraction of the cost.
#[allow(clippy::too_many_arguments)]
pub fn fit_plane_pixels(
    idx: &[u32],
    points: &[Vector3<f32>],
    rays: &[Vector3<f32>],
    sigmas: &[f32],
    origin: &Vector3<f64>,
    m: &Moments,
    n0: &Vector3<f64>,
    floor_m: f64,
) -> Option<SurfaceFit> {
    fit_plane_blocks(idx, &[], points, rays, sigmas, origin, m, n0, floor_m)
}

/// [`fit_plane_pixels`] of the pixels `idx` together with blocks of points given by their
/// [`Moments`] (about the same `origin`; e.g. phase 1's fast-path cells, whose pixels are not
/// in `idx`), `m` the unweighted moments of all of them. The points of one block share one
/// weight, that of the block's mean predicted variance along `n0`:
/// `1 / (n0^T (rr / n) n0 + floor^2)`, so a block costs a few operations instead of a pass
/// over its pixels.
///
/// A block whose pixels have one predicted variance along `n0` (one range sigma and ray angle)
/// contributes exactly what its pixels would; a cell of a few pixels on one face, whose sigmas
/// and rays change by parts in a thousand across it, nearly so (the weights differ at second
/// order in that spread).
#[allow(clippy::too_many_arguments)]
pub fn fit_plane_blocks(
    idx: &[u32],
    blocks: &[&Moments],
    points: &[Vector3<f32>],
    rays: &[Vector3<f32>],
    sigmas: &[f32],
    origin: &Vector3<f64>,
    m: &Moments,
    n0: &Vector3<f64>,
    floor_m: f64,
) -> Option<SurfaceFit> {
    let pixels = idx.iter().map(|&p| {
        let p = p as usize;
        (points[p].cast(), rays[p].cast(), f64::from(sigmas[p]))
    });
    fit_plane_blocks_of(pixels, idx.len(), blocks, origin, m, n0, floor_m)
}

/// [`fit_plane_blocks`] of `count` pixels given as `(point, ray, range sigma)` (each the f64
/// of the images' f32 values).
pub(crate) fn fit_plane_blocks_of(
    pixels: impl Iterator<Item = (Vector3<f64>, Vector3<f64>, f64)>,
    count: usize,
    blocks: &[&Moments],
    origin: &Vector3<f64>,
    m: &Moments,
    n0: &Vector3<f64>,
    floor_m: f64,
) -> Option<SurfaceFit> {
    let npts = count + blocks.iter().map(|b| b.n as usize).sum::<usize>();
    if npts < 3 {
        return None;
    }
    let floor2 = floor_m * floor_m;
    let (mut w_sum, mut sw, mut sww) = (0.0, Vector3::zeros(), Matrix3::zeros());
    for (x, ray, sigma) in pixels {
        let x = x - origin;
        let s = sigma * n0.dot(&ray);
        let w = 1.0 / (s * s + floor2).max(1e-18);
        w_sum += w;
        sw += x * w;
        // The upper triangle of `x x^T w` (each entry `(x_a x_b) w`), mirrored below.
        for b in 0..3 {
            for a in 0..=b {
                sww[(a, b)] += x[a] * x[b] * w;
            }
        }
    }
    for b in blocks {
        if b.n <= 0.0 {
            continue;
        }
        let w = 1.0 / (n0.dot(&(b.rr * n0)) / b.n + floor2).max(1e-18);
        w_sum += w * b.n;
        sw += b.s * w;
        for c in 0..3 {
            for a in 0..=c {
                sww[(a, c)] += b.ss[(a, c)] * w;
            }
        }
    }
    mirror_upper(&mut sww);
    let cw = sw / w_sum;
    let scatter = sww - cw * cw.transpose() * w_sum;
    let eig = scatter.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    if eig.eigenvalues[order[1]] <= 1e-12 * eig.eigenvalues[order[0]].max(1e-300) {
        return None;
    }
    let c_abs = cw + origin;
    let mut n = eig.eigenvectors.column(order[2]).into_owned();
    if n.dot(&c_abs) > 0.0 {
        n = -n;
    }
    let e1 = eig.eigenvectors.column(order[0]).into_owned();
    let e2 = n.cross(&e1);
    let chi2 = n.dot(&(scatter * n)).max(0.0);
    let info = Matrix3::new(
        e1.dot(&(scatter * e1)),
        e1.dot(&(scatter * e2)),
        0.0,
        e2.dot(&(scatter * e1)),
        e2.dot(&(scatter * e2)),
        0.0,
        0.0,
        0.0,
        w_sum,
    );
    let cov3 = info.try_inverse()?;
    let npts_f = npts as f64;
    let scale = (chi2 / (npts_f - 3.0).max(1.0)).max(1.0);
    let mut t = SMatrix::<f64, 4, 3>::zeros();
    for k in 0..3 {
        t[(k, 0)] = e1[k];
        t[(k, 1)] = e2[k];
    }
    t[(3, 0)] = e1.dot(&c_abs);
    t[(3, 1)] = e2.dot(&c_abs);
    t[(3, 2)] = 1.0;
    let cov4: Matrix4<f64> = t * cov3 * t.transpose() * scale;
    let d_rel = n.dot(&cw);
    let sum_r2 = n.dot(&(m.ss * n)) - 2.0 * d_rel * n.dot(&m.s) + m.n * d_rel * d_rel;
    let rms = (sum_r2.max(0.0) / m.n.max(1.0)).sqrt();
    let expected = (n.dot(&(m.rr * n)) / m.n.max(1.0) + floor2).sqrt();
    Some(SurfaceFit {
        model: SurfaceModel::Plane {
            normal: n,
            offset_m: n.dot(&c_abs),
        },
        covariance: DMatrix::from_iterator(4, 4, cov4.iter().copied()),
        rms_m: rms,
        expected_rms_m: expected,
        points: npts,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! The fits against their previous implementations (two passes per Levenberg-Marquardt
    //! step, full outer products, separate information and statistics passes): the same
    //! arithmetic per accumulator in the same order, so the results must be equal bit for bit.
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// Damped Gauss-Newton over K local parameters; `linearize` returns (residual, Jacobian, weight)
    /// per point at the current model, `residual` the same residual and weight without the
    /// Jacobian (to judge candidate steps), `update` applies a step. Returns the final information.
    fn levenberg_marquardt_reference<const K: usize, M: Copy>(
        data: &FitData,
        mut model: M,
        iterations: u32,
        linearize: impl Fn(&M, &Vector3<f64>, usize) -> (f64, SVector<f64, K>, f64),
        residual: impl Fn(&M, &Vector3<f64>, usize) -> (f64, f64),
        update: impl Fn(&M, &SVector<f64, K>) -> Option<M>,
    ) -> Option<(M, SMatrix<f64, K, K>)> {
        // The normal equations at a model; a candidate step is judged by its cost alone and the
        // normal equations are formed only for the steps taken.
        let normal_eq = |m: &M| -> (SMatrix<f64, K, K>, SVector<f64, K>) {
            let mut jtj = SMatrix::<f64, K, K>::zeros();
            let mut jtr = SVector::<f64, K>::zeros();
            for (i, x) in data.points.iter().enumerate() {
                let (r, j, w) = linearize(m, x, i);
                jtj += j * j.transpose() * w;
                jtr += j * (w * r);
            }
            (jtj, jtr)
        };
        let cost = |m: &M| -> f64 {
            let mut c = 0.0;
            for (i, x) in data.points.iter().enumerate() {
                let (r, w) = residual(m, x, i);
                c += w * r * r;
            }
            c
        };
        let mut c = cost(&model);
        let (mut jtj, mut jtr) = normal_eq(&model);
        let mut lambda = 1e-3;
        for _ in 0..iterations {
            let mut improved = false;
            for _ in 0..10 {
                let mut a = jtj;
                for k in 0..K {
                    a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let step = -chol.solve(&jtr);
                if predicted_decrease(&jtj, &jtr, &step) <= LM_RELATIVE_TOLERANCE * c {
                    break;
                }
                let Some(candidate) = update(&model, &step) else {
                    lambda *= 10.0;
                    continue;
                };
                let c2 = cost(&candidate);
                if c2.is_finite() && c2 <= c {
                    let rel = (c - c2) / c.max(1e-300);
                    model = candidate;
                    c = c2;
                    (jtj, jtr) = normal_eq(&model);
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = rel > LM_RELATIVE_TOLERANCE;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        Some((model, jtj))
    }

    /// [`fit_cylinder`] started from a given cylinder (axis `a0` through `p0`, radius `r0`), for
    /// instance the fit of a subsample: weighted Levenberg-Marquardt on the geometric distance,
    /// covariance at the solution. `None` when ill-posed or the radius exceeds `max_radius_m`.
    pub fn refine_cylinder_reference(
        data: &FitData,
        a0: Vector3<f64>,
        p0: Vector3<f64>,
        r0: f64,
        max_radius_m: f64,
        iterations: u32,
    ) -> Option<SurfaceFit> {
        let n_pts = data.points.len();
        if n_pts < 8 || !(r0.is_finite() && r0 > 0.0) {
            return None;
        }
        let a0 = a0.try_normalize(1e-12)?;
        let c = centroid(data.points);
        let init = Cyl::new(a0, p0, r0);
        let recentre = |cy: Cyl| Cyl {
            p: cy.p + cy.a * (c - cy.p).dot(&cy.a),
            ..cy
        };
        let (cyl, _) = levenberg_marquardt_reference::<5, Cyl>(
            data,
            recentre(init),
            iterations,
            |cy, x, i| {
                let (b1, b2) = (cy.b1, cy.b2);
                let w = x - cy.p;
                let t = w.dot(&cy.a);
                let q = w - cy.a * t;
                let rho = q.norm().max(1e-12);
                let nq = q / rho;
                let j = SVector::<f64, 5>::from([
                    -t * nq.dot(&b1),
                    -t * nq.dot(&b2),
                    -nq.dot(&b1),
                    -nq.dot(&b2),
                    -1.0,
                ]);
                (rho - cy.r, j, 1.0 / data.var_perp(i, &nq))
            },
            |cy, x, i| {
                let w = x - cy.p;
                let q = w - cy.a * w.dot(&cy.a);
                let rho = q.norm().max(1e-12);
                (rho - cy.r, 1.0 / data.var_perp(i, &(q / rho)))
            },
            |cy, s| {
                let (b1, b2) = (cy.b1, cy.b2);
                let a = (cy.a + b1 * s[0] + b2 * s[1]).try_normalize(1e-12)?;
                let r = cy.r + s[4];
                (r > 0.0).then(|| recentre(Cyl::new(a, cy.p + b1 * s[2] + b2 * s[3], r)))
            },
        )?;
        if !(cyl.r.is_finite() && cyl.r <= max_radius_m) {
            return None;
        }
        // Information at the solution, in the basis of the final axis.
        let (b1, b2) = basis(&cyl.a);
        let mut info = SMatrix::<f64, 5, 5>::zeros();
        for (i, x) in data.points.iter().enumerate() {
            let w = x - cyl.p;
            let t = w.dot(&cyl.a);
            let q = w - cyl.a * t;
            let rho = q.norm().max(1e-12);
            let nq = q / rho;
            let j = SVector::<f64, 5>::from([
                -t * nq.dot(&b1),
                -t * nq.dot(&b2),
                -nq.dot(&b1),
                -nq.dot(&b2),
                -1.0,
            ]);
            info += j * j.transpose() / data.var_perp(i, &nq);
        }
        let cov5 = info.try_inverse()?;
        let model = SurfaceModel::Cylinder {
            axis: cyl.a,
            point: cyl.p,
            radius_m: cyl.r,
        };
        let (rms, exp, chi2) = data.stats(&model);
        let scale = (chi2 / (n_pts as f64 - 5.0).max(1.0)).max(1.0);
        let mut t = SMatrix::<f64, 7, 5>::zeros();
        let cp = c - cyl.p;
        for k in 0..3 {
            t[(k, 0)] = b1[k];
            t[(k, 1)] = b2[k];
            t[(3 + k, 0)] = cp.dot(&b1) * cyl.a[k];
            t[(3 + k, 1)] = cp.dot(&b2) * cyl.a[k];
            t[(3 + k, 2)] = b1[k];
            t[(3 + k, 3)] = b2[k];
        }
        t[(6, 4)] = 1.0;
        let cov7 = t * cov5 * t.transpose() * scale;
        Some(SurfaceFit {
            model,
            covariance: DMatrix::from_iterator(7, 7, cov7.iter().copied()),
            rms_m: rms,
            expected_rms_m: exp,
            points: n_pts,
        })
    }

    /// [`fit_sphere`] started from a given sphere (centre, radius), for instance the fit of a
    /// subsample. `None` when ill-posed or the radius exceeds `max_radius_m`.
    pub fn refine_sphere_reference(
        data: &FitData,
        center: Vector3<f64>,
        radius_m: f64,
        max_radius_m: f64,
        iterations: u32,
    ) -> Option<SurfaceFit> {
        let n_pts = data.points.len();
        if n_pts < 8 || !(radius_m.is_finite() && radius_m > 0.0) {
            return None;
        }
        let init = (center, radius_m);
        let lin = |m: &(Vector3<f64>, f64), x: &Vector3<f64>, i: usize| {
            let d = x - m.0;
            let dist = d.norm().max(1e-12);
            let u = d / dist;
            (
                dist - m.1,
                SVector::<f64, 4>::from([-u.x, -u.y, -u.z, -1.0]),
                1.0 / data.var_perp(i, &u),
            )
        };
        let (sph, info) = levenberg_marquardt_reference::<4, (Vector3<f64>, f64)>(
            data,
            init,
            iterations,
            lin,
            |m, x, i| {
                let d = x - m.0;
                let dist = d.norm().max(1e-12);
                (dist - m.1, 1.0 / data.var_perp(i, &(d / dist)))
            },
            |m, s| {
                let r = m.1 + s[3];
                (r > 0.0).then(|| (m.0 + Vector3::new(s[0], s[1], s[2]), r))
            },
        )?;
        if !(sph.1.is_finite() && sph.1 <= max_radius_m) {
            return None;
        }
        let model = SurfaceModel::Sphere {
            center: sph.0,
            radius_m: sph.1,
        };
        let (rms, exp, chi2) = data.stats(&model);
        let scale = (chi2 / (n_pts as f64 - 4.0).max(1.0)).max(1.0);
        let mut info_final = SMatrix::<f64, 4, 4>::zeros();
        for (i, x) in data.points.iter().enumerate() {
            let (_, j, w) = lin(&sph, x, i);
            info_final += j * j.transpose() * w;
        }
        let _ = info;
        let cov = info_final.try_inverse()? * scale;
        Some(SurfaceFit {
            model,
            covariance: DMatrix::from_iterator(4, 4, cov.iter().copied()),
            rms_m: rms,
            expected_rms_m: exp,
            points: n_pts,
        })
    }

    /// Weighted least-squares plane of the pixels `idx` of `points` in one pass: weights from the
    /// noise model along the initial normal `n0` (`1 / ((sigma_r n0.ray)^2 + floor^2)`), the
    /// covariance of `[nx, ny, nz, d]` from the information matrix (inflated by the reduced
    /// chi-square when above 1), residual statistics from the unweighted moments `m` of the same
    /// pixels. Equivalent to [`fit_plane`] with one reweighting, at a fraction of the cost.
    #[allow(clippy::too_many_arguments)]
    pub fn fit_plane_pixels_reference(
        idx: &[u32],
        points: &[Vector3<f64>],
        rays: &[Vector3<f64>],
        sigmas: &[f64],
        origin: &Vector3<f64>,
        m: &Moments,
        n0: &Vector3<f64>,
        floor_m: f64,
    ) -> Option<SurfaceFit> {
        if idx.len() < 3 {
            return None;
        }
        let floor2 = floor_m * floor_m;
        let (mut w_sum, mut sw, mut sww) = (0.0, Vector3::zeros(), Matrix3::zeros());
        for &p in idx {
            let p = p as usize;
            let x = points[p] - origin;
            let s = sigmas[p] * n0.dot(&rays[p]);
            let w = 1.0 / (s * s + floor2).max(1e-18);
            w_sum += w;
            sw += x * w;
            sww += x * x.transpose() * w;
        }
        let cw = sw / w_sum;
        let scatter = sww - cw * cw.transpose() * w_sum;
        let eig = scatter.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        if eig.eigenvalues[order[1]] <= 1e-12 * eig.eigenvalues[order[0]].max(1e-300) {
            return None;
        }
        let c_abs = cw + origin;
        let mut n = eig.eigenvectors.column(order[2]).into_owned();
        if n.dot(&c_abs) > 0.0 {
            n = -n;
        }
        let e1 = eig.eigenvectors.column(order[0]).into_owned();
        let e2 = n.cross(&e1);
        let chi2 = n.dot(&(scatter * n)).max(0.0);
        let info = Matrix3::new(
            e1.dot(&(scatter * e1)),
            e1.dot(&(scatter * e2)),
            0.0,
            e2.dot(&(scatter * e1)),
            e2.dot(&(scatter * e2)),
            0.0,
            0.0,
            0.0,
            w_sum,
        );
        let cov3 = info.try_inverse()?;
        let npts = idx.len() as f64;
        let scale = (chi2 / (npts - 3.0).max(1.0)).max(1.0);
        let mut t = SMatrix::<f64, 4, 3>::zeros();
        for k in 0..3 {
            t[(k, 0)] = e1[k];
            t[(k, 1)] = e2[k];
        }
        t[(3, 0)] = e1.dot(&c_abs);
        t[(3, 1)] = e2.dot(&c_abs);
        t[(3, 2)] = 1.0;
        let cov4: Matrix4<f64> = t * cov3 * t.transpose() * scale;
        let d_rel = n.dot(&cw);
        let sum_r2 = n.dot(&(m.ss * n)) - 2.0 * d_rel * n.dot(&m.s) + m.n * d_rel * d_rel;
        let rms = (sum_r2.max(0.0) / m.n.max(1.0)).sqrt();
        let expected = (n.dot(&(m.rr * n)) / m.n.max(1.0) + floor2).sqrt();
        Some(SurfaceFit {
            model: SurfaceModel::Plane {
                normal: n,
                offset_m: n.dot(&c_abs),
            },
            covariance: DMatrix::from_iterator(4, 4, cov4.iter().copied()),
            rms_m: rms,
            expected_rms_m: expected,
            points: idx.len(),
        })
    }

    /// Points of a surface seen from the origin: `surface(u, v)` for u, v uniform in [0, 1),
    /// moved along the ray by Gaussian range noise of sigma 1 to 5 mm.
    type F32Copies = (Vec<Vector3<f32>>, Vec<Vector3<f32>>, Vec<f32>);

    /// f32 copies of points, rays and sigmas (as a [`crate::frame::Cloud`] stores them), the
    /// f64 vectors rounded to the same values.
    fn f32_copies(
        pts: &mut [Vector3<f64>],
        rays: &mut [Vector3<f64>],
        sig: &mut [f64],
    ) -> F32Copies {
        let p32: Vec<Vector3<f32>> = pts.iter().map(|p| p.cast()).collect();
        let r32: Vec<Vector3<f32>> = rays.iter().map(|r| r.cast()).collect();
        let s32: Vec<f32> = sig.iter().map(|&x| x as f32).collect();
        for (a, b) in pts.iter_mut().zip(&p32) {
            *a = b.cast();
        }
        for (a, b) in rays.iter_mut().zip(&r32) {
            *a = b.cast();
        }
        for (a, b) in sig.iter_mut().zip(&s32) {
            *a = f64::from(*b);
        }
        (p32, r32, s32)
    }

    fn noisy(
        rng: &mut StdRng,
        n: usize,
        surface: impl Fn(f64, f64) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<f64>) {
        let (mut pts, mut rays, mut sig) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let p = surface(rng.random(), rng.random());
            let ray = p.normalize();
            let s = 0.001 + 0.004 * rng.random::<f64>();
            let e = Normal::new(0.0, s).unwrap().sample(rng);
            pts.push(p + ray * e);
            rays.push(ray);
            sig.push(s);
        }
        (pts, rays, sig)
    }

    #[test]
    fn refinements_equal_the_two_pass_reference() {
        let mut rng = StdRng::seed_from_u64(17);
        let mut fits = 0;
        for trial in 0..6 {
            let n = [9usize, 40, 600, 3000, 12, 250][trial];
            // Cylinder of radius 0.3 m, axis tilted, 3 m away; started from a perturbed model.
            let axis = Vector3::new(0.2, 1.0, 0.1 * trial as f64).normalize();
            let (b1, b2) = basis(&axis);
            let centre = Vector3::new(0.1, -0.2, 3.0);
            let (pts, rays, sig) = noisy(&mut rng, n, |u, v| {
                let phi = std::f64::consts::PI * (0.5 + u);
                centre + axis * (v - 0.5) + (b1 * phi.cos() + b2 * phi.sin()) * 0.3
            });
            let data = FitData {
                points: &pts,
                rays: &rays,
                sigmas: &sig,
                floor_m: 0.0005,
            };
            let a0 = (axis + b1 * 0.05).normalize();
            let p0 = centre + b2 * 0.02;
            for iterations in [0u32, 1, 3, 30] {
                let fast = refine_cylinder(&data, a0, p0, 0.33, 2.0, iterations);
                let reference = refine_cylinder_reference(&data, a0, p0, 0.33, 2.0, iterations);
                fits += fast.is_some() as usize;
                assert_eq!(
                    fast, reference,
                    "cylinder, {n} points, {iterations} iterations"
                );
            }
            // Sphere of radius 0.5 m.
            let c = Vector3::new(-0.3, 0.1, 4.0);
            let (pts, rays, sig) = noisy(&mut rng, n, |u, v| {
                let (th, ph) = (0.6 * (u - 0.5), 0.6 * (v - 0.5));
                c + Vector3::new(th.sin() * ph.cos(), ph.sin(), -th.cos() * ph.cos()) * 0.5
            });
            let data = FitData {
                points: &pts,
                rays: &rays,
                sigmas: &sig,
                floor_m: 0.0005,
            };
            for iterations in [0u32, 1, 3, 30] {
                let c0 = c + Vector3::new(0.03, -0.02, 0.05);
                let fast = refine_sphere(&data, c0, 0.45, 2.0, iterations);
                let reference = refine_sphere_reference(&data, c0, 0.45, 2.0, iterations);
                fits += fast.is_some() as usize;
                assert_eq!(
                    fast, reference,
                    "sphere, {n} points, {iterations} iterations"
                );
            }
        }
        assert!(fits >= 40, "the comparison needs successful fits ({fits})");
    }

    #[test]
    fn plane_pixels_equal_the_full_outer_product_reference() {
        let mut rng = StdRng::seed_from_u64(23);
        for n in [3usize, 7, 100, 5000] {
            let nrm = Vector3::new(0.1, -0.2, -1.0).normalize();
            let (e1, e2) = basis(&nrm);
            let (mut pts, mut rays, mut sig) = noisy(&mut rng, n, |u, v| {
                Vector3::new(0.0, 0.0, 5.0) + e1 * (u - 0.5) + e2 * (v - 0.5)
            });
            let (p32, r32, s32) = f32_copies(&mut pts, &mut rays, &mut sig);
            let origin = centroid(&pts) + Vector3::new(0.01, 0.0, -0.02);
            let mut m = Moments::ZERO;
            for k in 0..n {
                m.add(&(pts[k] - origin), &rays[k], sig[k]);
            }
            // Every other pixel, out of order.
            let idx: Vec<u32> = (0..n as u32).rev().step_by(2).collect();
            let n0 = -nrm;
            let fast = fit_plane_pixels(&idx, &p32, &r32, &s32, &origin, &m, &n0, 0.0005);
            let reference =
                fit_plane_pixels_reference(&idx, &pts, &rays, &sig, &origin, &m, &n0, 0.0005);
            assert!(fast.is_some() || idx.len() < 3);
            assert_eq!(fast, reference, "{n} points");
        }
    }

    /// Blocks given by their moments are the pixels they hold: exactly (to rounding) when the
    /// pixels of each block share one predicted variance along `n0` (here: one range sigma
    /// and one ray per block, the points spread over the plane), and for one-pixel blocks,
    /// whose mean predicted variance is the pixel's.
    #[test]
    fn blocks_of_one_predicted_variance_fit_as_their_pixels() {
        let mut rng = StdRng::seed_from_u64(31);
        let nrm = Vector3::new(0.15, -0.1, -1.0).normalize();
        let (e1, e2) = basis(&nrm);
        let (mut pts, mut rays, mut sig) = (Vec::new(), Vec::new(), Vec::new());
        // 40 blocks of 16 points: each block one sigma (1 to 5 mm) and one ray.
        for _ in 0..40 {
            let s = 0.001 + 0.004 * rng.random::<f64>();
            let ray = (Vector3::new(0.0, 0.0, 5.0)
                + e1 * (rng.random::<f64>() - 0.5)
                + e2 * (rng.random::<f64>() - 0.5))
                .normalize();
            for _ in 0..16 {
                let p = Vector3::new(0.0, 0.0, 5.0)
                    + e1 * (rng.random::<f64>() - 0.5)
                    + e2 * (rng.random::<f64>() - 0.5);
                let e = Normal::new(0.0, s).unwrap().sample(&mut rng);
                pts.push(p + ray * e);
                rays.push(ray);
                sig.push(s);
            }
        }
        let (p32, r32, s32) = f32_copies(&mut pts, &mut rays, &mut sig);
        let origin = centroid(&pts);
        let mut all = Moments::ZERO;
        let mut blocks = vec![Moments::ZERO; 40];
        for k in 0..pts.len() {
            all.add(&(pts[k] - origin), &rays[k], sig[k]);
            blocks[k / 16].add(&(pts[k] - origin), &rays[k], sig[k]);
        }
        let n0 = -nrm;
        let close = |a: &SurfaceFit, b: &SurfaceFit| {
            let (pa, pb) = (a.model.parameters(), b.model.parameters());
            let dp = pa
                .iter()
                .zip(&pb)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            let dc = (&a.covariance - &b.covariance).abs().max();
            assert!(dp < 1e-9, "parameters differ by {dp}");
            assert!(
                dc < 1e-9 * a.covariance.abs().max(),
                "covariances differ by {dc}"
            );
            assert_eq!(a.points, b.points);
            assert!((a.rms_m - b.rms_m).abs() < 1e-12);
        };
        let idx: Vec<u32> = (0..pts.len() as u32).collect();
        let pixels = fit_plane_pixels(&idx, &p32, &r32, &s32, &origin, &all, &n0, 0.0005).unwrap();
        // Half the blocks by their moments, the other half's pixels one by one.
        let whole: Vec<&Moments> = blocks.iter().step_by(2).collect();
        let rest: Vec<u32> = idx.iter().copied().filter(|&q| (q / 16) % 2 == 1).collect();
        let mixed = fit_plane_blocks(&rest, &whole, &p32, &r32, &s32, &origin, &all, &n0, 0.0005);
        close(&pixels, &mixed.unwrap());
        // Every pixel a block of its own (with its own sigma and ray).
        let singles: Vec<Moments> = (0..pts.len())
            .map(|k| {
                let mut m = Moments::ZERO;
                m.add(&(pts[k] - origin), &rays[k], sig[k]);
                m
            })
            .collect();
        let refs: Vec<&Moments> = singles.iter().collect();
        let single = fit_plane_blocks(&[], &refs, &p32, &r32, &s32, &origin, &all, &n0, 0.0005);
        close(&pixels, &single.unwrap());
        // Fewer than three points in all: no plane; empty blocks add nothing.
        let empty = Moments::ZERO;
        assert!(
            fit_plane_blocks(
                &[0, 1],
                &[&empty],
                &p32,
                &r32,
                &s32,
                &origin,
                &all,
                &n0,
                0.0005
            )
            .is_none()
        );
    }

    /// The upper-triangle sums are the full outer-product moments bit for bit (the same
    /// products in the same order; the lower triangle is the upper one since `a b = b a`).
    #[test]
    fn moment_sum_equals_moments_bit_for_bit() {
        let mut rng = StdRng::seed_from_u64(29);
        for n in [0usize, 1, 5, 1000] {
            let (pts, rays, sig) = noisy(&mut rng, n, |u, v| {
                Vector3::new(u - 0.5, 0.3 * (v - 0.5), 4.0 + u * v)
            });
            let origin = Vector3::new(0.2, -0.1, 3.0);
            let (mut full, mut upper) = (Moments::ZERO, MomentSum::default());
            for k in 0..n {
                let x = pts[k] - origin;
                full.add(&x, &rays[k], sig[k]);
                upper.add(&x, &rays[k], sig[k]);
            }
            assert_eq!(upper.moments(), full, "{n} points");
            // Adding a set's moments is `merged`.
            let mut twice = upper;
            twice.add_moments(&full);
            assert_eq!(twice.moments(), full.merged(&full), "{n} points, merged");
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod quadric_tests {
    //! Laws of the general quadric: the model's distance, normal and projection against a
    //! sphere written as a quadric, the frame coefficients against the normalised ones, exact
    //! recovery from noise-free points, refusal of a plane pair, and an honest covariance.
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// The sphere |x - c0| = r as a quadric in the coordinates u = (x - center) / s.
    fn sphere_quadric(c0: Vector3<f64>, r: f64, center: Vector3<f64>, s: f64) -> SurfaceModel {
        let dl = center - c0;
        let k = SVector::<f64, 10>::from([
            s * s,
            s * s,
            s * s,
            0.0,
            0.0,
            0.0,
            2.0 * s * dl.x,
            2.0 * s * dl.y,
            2.0 * s * dl.z,
            dl.norm_squared() - r * r,
        ])
        .normalize();
        SurfaceModel::Quadric {
            coefficients: k.into(),
            center,
            scale_m: s,
        }
    }

    /// The frame polynomial of `Surface.msg` coefficients at x.
    fn frame_value(p: &[f64], x: &Vector3<f64>) -> f64 {
        p[0] * x.x * x.x
            + p[1] * x.y * x.y
            + p[2] * x.z * x.z
            + p[3] * x.x * x.y
            + p[4] * x.y * x.z
            + p[5] * x.x * x.z
            + p[6] * x.x
            + p[7] * x.y
            + p[8] * x.z
            + p[9]
    }

    #[test]
    fn sphere_as_quadric_distance_normal_projection_and_frame_coefficients() {
        let (c0, r) = (Vector3::new(0.3, -0.2, 5.0), 0.8);
        let model = sphere_quadric(c0, r, c0 + Vector3::new(0.1, 0.05, -0.6), 0.4);
        let p = model.parameters();
        assert_eq!(p.len(), 10);
        assert!((p.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..200 {
            let dir = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let d = rng.random_range(-0.005..0.005);
            let x = c0 + dir * (r + d);
            // First-order distance: exact up to d^2 / r (3e-5 m here).
            assert!((model.distance(&x) - d).abs() < 2.0 * d * d / r + 1e-12);
            assert!(model.normal_at(&x).dot(&dir) > 1.0 - 1e-12);
            let q = model.project(&x);
            assert!(((q - c0).norm() - r).abs() < 1e-12);
            // The frame coefficients describe the same surface (their value on it vanishes to
            // rounding; off it, it grows with the distance).
            let on = c0 + dir * r;
            assert!(frame_value(&p, &on).abs() < 1e-12);
            assert!(frame_value(&p, &x).abs() > 1e-6 * d.abs());
        }
    }

    /// Points of a surface patch seen from the origin, with their rays and range sigmas.
    struct Patch {
        points: Vec<Vector3<f64>>,
        rays: Vec<Vector3<f64>>,
        sigmas: Vec<f64>,
    }

    impl Patch {
        fn data(&self) -> FitData<'_> {
            FitData {
                points: &self.points,
                rays: &self.rays,
                sigmas: &self.sigmas,
                floor_m: 0.0,
            }
        }
    }

    fn patch(points: Vec<Vector3<f64>>, sigma: f64) -> Patch {
        let rays = points.iter().map(|x| x.normalize()).collect();
        let n = points.len();
        Patch {
            points,
            rays,
            sigmas: vec![sigma; n],
        }
    }

    /// `f(u, v)` over a 30 x 30 grid of (u, v) in [-0.5, 0.5]^2.
    fn grid(f: impl Fn(f64, f64) -> Vector3<f64>) -> Vec<Vector3<f64>> {
        (0..30)
            .flat_map(|i| (0..30).map(move |j| (-0.5 + i as f64 / 29.0, -0.5 + j as f64 / 29.0)))
            .map(|(u, v)| f(u, v))
            .collect()
    }

    /// The frame coefficients (unit norm) of the axis-aligned ellipsoid with centre `c`.
    fn ellipsoid_coefficients(c: &Vector3<f64>, radii: &Vector3<f64>) -> SVector<f64, 10> {
        let a = radii.map(|r| 1.0 / (r * r));
        SVector::<f64, 10>::from([
            a.x,
            a.y,
            a.z,
            0.0,
            0.0,
            0.0,
            -2.0 * a.x * c.x,
            -2.0 * a.y * c.y,
            -2.0 * a.z * c.z,
            a.x * c.x * c.x + a.y * c.y * c.y + a.z * c.z * c.z - 1.0,
        ])
        .normalize()
    }

    fn ellipsoid_points(
        c: Vector3<f64>,
        radii: Vector3<f64>,
        noise: f64,
        rng: &mut StdRng,
    ) -> Vec<Vector3<f64>> {
        let nrm = Normal::new(0.0, noise.max(1e-300)).unwrap();
        let mut pts = Vec::new();
        // Most of the half facing the origin (z below the centre): a patch that determines all
        // nine shape parameters (a small cap leaves the ellipsoid's far side free, and the
        // linearised covariance then means little).
        for i in 0..20 {
            for j in 0..20 {
                let th = 1.9 + 1.2 * (i as f64 / 19.0);
                let ph = -1.5 + 3.0 * (j as f64 / 19.0);
                let dir = Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                let x = c + dir.component_mul(&radii);
                let e = if noise > 0.0 { nrm.sample(rng) } else { 0.0 };
                pts.push(x + x.normalize() * e);
            }
        }
        pts
    }

    #[test]
    fn noise_free_ellipsoid_recovered_exactly() {
        let (c, radii) = (Vector3::new(0.2, 0.1, 6.0), Vector3::new(0.9, 0.6, 0.4));
        let mut rng = StdRng::seed_from_u64(1);
        let pa = patch(ellipsoid_points(c, radii, 0.0, &mut rng), 1e-3);
        let data = pa.data();
        let fit = fit_quadric(&data, 50.0, 30, 4.0).unwrap();
        assert!(fit.rms_m < 1e-9, "rms {}", fit.rms_m);
        // The true frame coefficients, up to scale and sign.
        let truth = ellipsoid_coefficients(&c, &radii);
        let p = SVector::<f64, 10>::from_iterator(fit.model.parameters());
        assert!(p.dot(&truth).abs() > 1.0 - 1e-12, "{p} vs {truth}");
        // The normal side faces the sensor: the outside of the ellipsoid.
        let x = pa.points[200];
        assert!(fit.model.normal_at(&x).dot(&(x - c)) > 0.0);
    }

    #[test]
    fn plane_pair_refused_at_its_crease() {
        // A roof: two planes meeting at 90 deg along a line across the view, 6 m away.
        let pts = grid(|u, v| Vector3::new(u, v, 6.0 + u.abs()));
        let pa = patch(pts, 1e-3);
        let data = pa.data();
        // The pair (z - 6 - u)(z - 6 + u) = 0 fits exactly, but its gradient vanishes on the
        // crease.
        assert!(fit_quadric(&data, 50.0, 30, 1e9).is_none());
    }

    /// The curvature radius of a sphere written as a quadric is its radius; a patch of a 15 m
    /// sphere is refused as a quadric under a 10 m bound (planar pieces, as for spheres) and
    /// kept, with its radius, under a 20 m one.
    #[test]
    fn quadric_curvature_radius_and_its_bound() {
        let (c0, r) = (Vector3::new(0.3, -0.2, 5.0), 0.8);
        let model = sphere_quadric(c0, r, c0 + Vector3::new(0.1, 0.05, -0.6), 0.4);
        let x = c0 + Vector3::new(0.2, -0.1, -1.0).normalize() * (r + 0.003);
        assert!((quadric_curvature_radius_m(&model, &x) - r).abs() < 1e-9);
        let (c0, r) = (Vector3::new(0.0, 0.0, 21.0), 15.0);
        let pts = grid(|u, v| c0 + Vector3::new(0.3 * u, 0.3 * v, -1.0).normalize() * r);
        let pa = patch(pts, 1e-4);
        let data = pa.data();
        assert!(fit_quadric(&data, 10.0, 30, 1e9).is_none());
        let fit = fit_quadric(&data, 20.0, 30, 1e9).unwrap();
        let radius = quadric_curvature_radius_m(&fit.model, &pa.points[450]);
        assert!((radius - r).abs() < 0.01 * r, "{radius}");
    }

    #[test]
    fn parallel_plane_pair_refused_by_its_rank() {
        // Two parallel faces 0.3 m apart (no crease, no singular point on either): the pair
        // (z - 6)(z - 6.3) = 0 fits exactly, and its homogeneous matrix has rank 2.
        let pts = grid(|u, v| Vector3::new(u, v, if u < 0.0 { 6.0 } else { 6.3 }));
        let pa = patch(pts, 1e-3);
        let data = pa.data();
        assert!(fit_quadric(&data, 50.0, 30, 1e9).is_none());
        // The law: rank 2 for a product of two linear forms, not for a cone or sphere.
        let pair = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.3, 0.0];
        assert!(quadric_rank3_ratio(&pair) < 1e-12);
        let cone = [1.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(quadric_rank3_ratio(&cone) > 0.99);
    }

    /// Over repeated noisy fits of one ellipsoid patch, the spread of the frame coefficients
    /// matches the reported covariance: the mean NEES in the 9-dimensional tangent space (the
    /// scale is fixed by the unit norm) is 9 within its sampling error.
    #[test]
    fn covariance_matches_the_spread_of_noisy_fits() {
        let (c, radii) = (Vector3::new(0.2, 0.1, 6.0), Vector3::new(0.9, 0.6, 0.4));
        let mut rng = StdRng::seed_from_u64(7);
        let trials = 60;
        let mut fits = Vec::new();
        for _ in 0..trials {
            let pa = patch(ellipsoid_points(c, radii, 0.002, &mut rng), 0.002);
            let data = pa.data();
            let f = fit_quadric(&data, 50.0, 30, 4.0).unwrap();
            fits.push((
                SVector::<f64, 10>::from_iterator(f.model.parameters()),
                f.covariance.clone(),
            ));
        }
        // Truth coefficients (as in the exact test), sign-aligned with each fit.
        let truth = ellipsoid_coefficients(&c, &radii);
        let mut nees = 0.0;
        for (p, cov) in &fits {
            let t = if p.dot(&truth) < 0.0 { -truth } else { truth };
            let d = DMatrix::from_iterator(10, 1, (p - t).iter().copied());
            let pinv = cov.clone().pseudo_inverse(1e-9 * cov.norm()).unwrap();
            nees += (d.transpose() * pinv * d)[(0, 0)];
        }
        let mean = nees / trials as f64;
        // chi^2(9) mean 9, sd of the mean of 60 sqrt(18 / 60) = 0.55: 4 sd.
        println!("mean NEES {mean}");
        assert!((mean - 9.0).abs() < 2.2, "mean NEES {mean}");
    }
}
