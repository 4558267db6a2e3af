//! Grouping (VISTA phase 2, first half): flat pixels that are adjacent and co-planar (or lie on
//! one smooth surface) grow into regions; each region gets the lowest-order model that explains
//! it within noise (plane, cylinder, sphere: variable order after Besl and Jain); a smooth
//! region that no single model explains is split by plane-seeded growing; adjacent regions split
//! by noise are merged when their union is still explained by one model; regions below the
//! size threshold are noise; finally surfaces reclaim the boundary pixels that fit them.

use crate::SegmentationParams;
use crate::features::edge_contacts;
use crate::fit::{
    FitData, MomentSum, Moments, SurfaceFit, SurfaceModel, fit_cylinder, fit_plane_blocks_of,
    fit_quadric, fit_sphere, refine_cylinder, refine_quadric, refine_sphere,
};
use crate::frame::{Cloud, RangeFrame};
use crate::local::{
    self, LocalFits, STATE_FLAT, STATE_INVALID, STATE_ROOF, STATE_STEP, jump_threshold_tan,
};
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// A surface region: its pixels and its fit.
#[derive(Clone, Debug)]
pub struct Region {
    /// Pixel indices (row-major), in no particular order.
    pub pixels: Vec<u32>,
    /// First pixel in raster order (the smallest index).
    pub first: u32,
    /// Pixels the fit was computed from (the flat core).
    pub core: Vec<u32>,
    /// Model fit of the core.
    pub fit: SurfaceFit,
}

/// Result of grouping.
#[derive(Clone, Debug)]
pub struct Grouping {
    /// Region of every pixel: 0 none, k for `regions[k - 1]`.
    pub labels: Vec<u32>,
    /// The surfaces.
    pub regions: Vec<Region>,
    /// Regions below `min_surface_pixels`, reported as noise.
    pub noise_regions: u32,
    /// Pixels of those noise regions not reclaimed by a surface.
    pub noise_pixels: u32,
}

/// One contact between two labelled pixels along a row or column, across at most
/// `adjacency_max_gap_px` unlabelled valid pixels.
#[derive(Clone, Copy, Debug)]
pub struct Contact {
    /// Pixel of the first surface.
    pub a: u32,
    /// Pixel of the second surface.
    pub b: u32,
    /// Unlabelled pixels between them.
    pub gap: u32,
    /// True when the contact runs along a row (horizontal neighbours).
    pub horizontal: bool,
}

/// Contacts between differently labelled pixels, keyed by (smaller label, larger label); the
/// contact's `a` pixel belongs to the smaller label. The plain row and column scans: the reference
/// that [`crate::features::edge_contacts`] (one sequential sweep, what the grouping and the feature
/// map use) is tested equal to.
pub fn contacts(
    labels: &[u32],
    valid: &[bool],
    w: usize,
    h: usize,
    max_gap: usize,
) -> BTreeMap<(u32, u32), Vec<Contact>> {
    let mut out: BTreeMap<(u32, u32), Vec<Contact>> = BTreeMap::new();
    // One scan line (a row or a column): `start + k * stride` for k in 0..len. A plain index
    // loop (not a boxed iterator) so the compiler sees the strides.
    // Consecutive contacts are mostly of one pair: they are collected in a run and moved into
    // the map when the pair changes (per-pair order is unchanged), instead of one map look-up
    // per contact.
    let mut run_key = (0u32, 0u32);
    let mut run: Vec<Contact> = Vec::new();
    let mut scan = |start: usize, stride: usize, len: usize, horizontal: bool| {
        let mut last: Option<usize> = None;
        let mut gap = 0usize;
        for k in 0..len {
            let p = start + k * stride;
            if !valid[p] {
                last = None;
                continue;
            }
            let l = labels[p];
            if l == 0 {
                gap += 1;
                if gap > max_gap {
                    last = None;
                }
                continue;
            }
            if let Some(q) = last {
                let lq = labels[q];
                if lq != l {
                    let (key, a, b) = if lq < l {
                        ((lq, l), q, p)
                    } else {
                        ((l, lq), p, q)
                    };
                    let c = Contact {
                        a: a as u32,
                        b: b as u32,
                        gap: gap as u32,
                        horizontal,
                    };
                    if key != run_key {
                        if !run.is_empty() {
                            out.entry(run_key).or_default().append(&mut run);
                        }
                        run_key = key;
                    }
                    run.push(c);
                }
            }
            last = Some(p);
            gap = 0;
        }
    };
    for i in 0..h {
        scan(i * w, 1, w, true);
    }
    for j in 0..w {
        scan(j, w, h, false);
    }
    if !run.is_empty() {
        out.entry(run_key).or_default().append(&mut run);
    }
    out
}

/// True when the ranges across a contact jump (an occluding step).
pub fn contact_is_jump(frame: &RangeFrame, params: &SegmentationParams, c: &Contact) -> bool {
    JumpTest::new(frame, params).is_jump(c)
}

/// [`contact_is_jump`] for many contacts: the threshold's tangent computed once, the pitch of
/// the contact's direction only, the same arithmetic (bit for bit the same decisions).
pub(crate) struct JumpTest<'a> {
    frame: &'a RangeFrame,
    params: &'a SegmentationParams,
    tan_max: f64,
}

impl<'a> JumpTest<'a> {
    pub(crate) fn new(frame: &'a RangeFrame, params: &'a SegmentationParams) -> Self {
        JumpTest {
            frame,
            params,
            tan_max: params.max_incidence_angle_rad.tan(),
        }
    }

    /// [`contact_is_jump`] of `c`.
    #[inline]
    pub(crate) fn is_jump(&self, c: &Contact) -> bool {
        let frame = self.frame;
        let (a, b) = (c.a as usize, c.b as usize);
        let (ra, rb) = (frame.range_m[a] as f64, frame.range_m[b] as f64);
        let w = frame.width.max(1);
        let pitch = if c.horizontal {
            frame.column_pitch_rad(a % w)
        } else {
            frame.row_pitch_rad(a / w)
        };
        (ra - rb).abs()
            > jump_threshold_tan(
                self.params,
                self.tan_max,
                ra.min(rb),
                frame.sigma(a),
                frame.sigma(b),
                pitch,
                c.gap as f64 + 1.0,
            )
    }

    /// The contacts of `list` across a range jump.
    pub(crate) fn count(&self, list: &[Contact]) -> usize {
        list.iter().filter(|c| self.is_jump(c)).count()
    }
}

pub(crate) struct Ctx<'a> {
    pub frame: &'a RangeFrame,
    pub cloud: &'a Cloud,
    pub local: &'a LocalFits,
    pub params: &'a SegmentationParams,
}

/// A general quadric is taken only when its RMS residual (relative to the predicted) is at most
/// 1 / `QUADRIC_MIN_GAIN` of the best refused cylinder's or sphere's. A lower order that misses
/// the acceptance narrowly (a tube triangulated into facets, mixed pixels at its rims: 2.2-2.4
/// times the predicted against 2.0 accepted, measured on the truss strut at 10 m) is a shape
/// the lower order describes, and the region is split and merged into one; a quadric's nine
/// parameters would absorb its small misfit (1.8 times the predicted), and no model face
/// matches a quadric. A shape no lower order describes gains far more: a cone frustum 4.7x,
/// a dish antenna 6.3x (`tests/quadrics.rs`).
const QUADRIC_MIN_GAIN: f64 = 2.0;

/// Most points handed to a curved-surface fit while deciding the model; the accepted model is
/// then refitted on all points.
const CURVED_SAMPLE: usize = 600;

/// Most Levenberg-Marquardt iterations of the decision fits (from the algebraic estimate, a
/// cylinder or sphere that the data support converges in a few; one that needs more is not
/// accepted). The accepted model's refinement runs up to `max_fit_iterations`.
const DECISION_ITERATIONS: u32 = 10;

/// The larger robust spread of the two groups of the unit vectors `v`, relative to their
/// separation: `max(s1, s2) / |m2 - m1|` for the best split of `v` in two (infinite when fewer
/// than 6 vectors or no separation).
///
/// The vectors are projected on their principal direction (largest eigenvector of their
/// scatter) and cut where the between-group scatter is largest (two-means in one dimension);
/// `m1`, `m2` are the groups' medians and `s1`, `s2` their spreads (1.2533 times the mean
/// absolute deviation about the median, a sigma for Gaussian groups), which a few vectors
/// between the groups (a crease's intermediate normals) move only in proportion. Laws:
/// vectors spread uniformly along an arc of width `S` (the normals of a cylinder, uniform in
/// the projection whether seen face-on or not) give 1.2533 (S / 8) / (S / 2) = 0.313; two
/// clusters of sigma `s` a distance `D` apart give `s / D`.
pub(crate) fn two_group_spread_ratio(v: &[Vector3<f64>]) -> f64 {
    let n = v.len();
    if n < 6 {
        return f64::INFINITY;
    }
    let mean = v.iter().sum::<Vector3<f64>>() / n as f64;
    let mut scatter = nalgebra::Matrix3::zeros();
    for x in v {
        let d = x - mean;
        scatter += d * d.transpose();
    }
    let eig = scatter.symmetric_eigen();
    let e = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
    let mut t: Vec<f64> = v.iter().map(|x| (x - mean).dot(&e)).collect();
    t.sort_unstable_by(f64::total_cmp);
    let sum: f64 = t.iter().sum();
    let (mut s1, mut best, mut cut) = (0.0, -1.0f64, 0usize);
    for k in 1..n {
        s1 += t[k - 1];
        let (n1, n2) = (k as f64, (n - k) as f64);
        let gap = s1 / n1 - (sum - s1) / n2;
        let between = n1 * n2 * gap * gap;
        if between > best {
            (best, cut) = (between, k);
        }
    }
    // Groups of fewer than 3 are no cluster.
    if cut < 3 || n - cut < 3 {
        return f64::INFINITY;
    }
    let median = |g: &[f64]| -> f64 {
        let m = g.len() / 2;
        if g.len() % 2 == 1 {
            g[m]
        } else {
            0.5 * (g[m - 1] + g[m])
        }
    };
    // Mean absolute deviation about the median, scaled to a sigma (sqrt(pi / 2) for a
    // Gaussian): the median absolute deviation would collapse to 0 on a thin cylinder's few
    // columns of equal normals.
    const MEAN_ABS_DEV_TO_SIGMA: f64 = 1.2533;
    let spread = |g: &[f64]| -> (f64, f64) {
        let m = median(g);
        let mean_dev = g.iter().map(|x| (x - m).abs()).sum::<f64>() / g.len() as f64;
        (m, MEAN_ABS_DEV_TO_SIGMA * mean_dev)
    };
    let ((m1, sp1), (m2, sp2)) = (spread(&t[..cut]), spread(&t[cut..]));
    let separation = m2 - m1;
    if separation.is_nan() || separation <= 0.0 {
        return f64::INFINITY;
    }
    sp1.max(sp2) / separation
}

/// A region while grouping: pixels, core moments, current model.
#[derive(Clone, Debug)]
struct Work {
    pixels: Vec<u32>,
    core: Vec<u32>,
    first: u32,
    moments: Moments,
    model: SurfaceModel,
    /// Full fit of a curved model (planes are fitted at the end from their moments' pixels).
    curved: Option<SurfaceFit>,
    /// Came from splitting a component no single model fitted: may be a facet of a curved
    /// surface, so merges with neighbours try curved models too.
    facet: bool,
}

/// The points, rays and range sigmas of a pixel set, gathered for a fit.
struct Gathered {
    points: Vec<Vector3<f64>>,
    rays: Vec<Vector3<f64>>,
    sigmas: Vec<f64>,
}

impl Gathered {
    fn data(&self, floor_m: f64) -> FitData<'_> {
        FitData {
            points: &self.points,
            rays: &self.rays,
            sigmas: &self.sigmas,
            floor_m,
        }
    }
}

impl Ctx<'_> {
    /// The lowest-order accepted curved model of `pixels` (cylinder, else sphere), or `None`.
    ///
    /// The decision is taken on a subsample of at most [`CURVED_SAMPLE`] points with at most
    /// [`DECISION_ITERATIONS`] Levenberg-Marquardt iterations from the algebraic estimate (a
    /// surface that needs more is not accepted); the accepted model is then refined on all
    /// points from the sample's solution, and once more without outliers.
    #[inline(never)]
    fn curved_fit(&self, pixels: &[u32]) -> Option<SurfaceFit> {
        if !(self.params.fit_cylinders || self.params.fit_spheres || self.params.fit_quadrics) {
            return None;
        }
        let p = self.params;
        let f = p.model_accept_factor;
        // Two tight clusters of local normals are two planes meeting at a crease (its roof
        // pixels missed by the window, the faces joined through a few flat pixels of the
        // crease), which a cylinder or sphere fits within noise on a small object (a 0.1 m body
        // at 10 m): refused, so that the region is split into its planes.
        if p.crease_spread_ratio > 0.0 {
            let normals: Vec<Vector3<f64>> = pixels
                .iter()
                .step_by(pixels.len().div_ceil(CURVED_SAMPLE).max(1))
                .map(|&q| self.local.normal(q as usize))
                .collect();
            if two_group_spread_ratio(&normals) < p.crease_spread_ratio {
                return None;
            }
        }
        // Points, rays and sigmas of a pixel set.
        let gather = |pix: &[u32]| Gathered {
            points: pix.iter().map(|&q| self.cloud.point(q as usize)).collect(),
            rays: pix.iter().map(|&q| self.cloud.ray(q as usize)).collect(),
            sigmas: pix
                .iter()
                .map(|&q| self.cloud.sigma_m(q as usize))
                .collect(),
        };
        let decide = |pix: &[u32]| -> Option<SurfaceFit> {
            let g = gather(pix);
            let data = g.data(p.residual_floor_m);
            // The cylinder's axis estimate also needs the local normals.
            let normals: Vec<Vector3<f64>> =
                pix.iter().map(|&q| self.local.normal(q as usize)).collect();
            let iters = p.max_fit_iterations.min(DECISION_ITERATIONS);
            // The best RMS / predicted ratio of the lower curved orders that were refused.
            let mut lower = f64::INFINITY;
            if p.fit_cylinders
                && let Some(c) = fit_cylinder(&data, &normals, p.max_curved_radius_m, iters)
            {
                if c.accepted(f) {
                    return Some(c);
                }
                lower = lower.min(c.rms_m / c.expected_rms_m);
            }
            if p.fit_spheres
                && let Some(s) = fit_sphere(&data, p.max_curved_radius_m, iters)
            {
                if s.accepted(f) {
                    return Some(s);
                }
                lower = lower.min(s.rms_m / s.expected_rms_m);
            }
            // The last order: a general quadric (estimates far from fitting are dropped before
            // their refinement), only where it explains the region clearly better than the
            // lower orders (see `QUADRIC_MIN_GAIN`).
            if p.fit_quadrics
                && let Some(q) = fit_quadric(&data, p.max_curved_radius_m, iters, 2.0 * f)
                && q.accepted(f)
                && lower >= QUADRIC_MIN_GAIN * q.rms_m / q.expected_rms_m
            {
                return Some(q);
            }
            None
        };
        let refine = |pix: &[u32], from: &SurfaceModel| -> Option<SurfaceFit> {
            let g = gather(pix);
            let data = g.data(p.residual_floor_m);
            let fit = match *from {
                SurfaceModel::Cylinder {
                    axis,
                    point,
                    radius_m,
                } => refine_cylinder(
                    &data,
                    axis,
                    point,
                    radius_m,
                    p.max_curved_radius_m,
                    p.max_fit_iterations,
                ),
                SurfaceModel::Sphere { center, radius_m } => refine_sphere(
                    &data,
                    center,
                    radius_m,
                    p.max_curved_radius_m,
                    p.max_fit_iterations,
                ),
                SurfaceModel::Quadric { .. } => {
                    refine_quadric(&data, from, p.max_curved_radius_m, p.max_fit_iterations)
                }
                SurfaceModel::Plane { .. } => None,
            }?;
            fit.accepted(f).then_some(fit)
        };
        let stride = pixels.len().div_ceil(CURVED_SAMPLE).max(1);
        let decision = if stride > 1 {
            let sample: Vec<u32> = pixels.iter().step_by(stride).copied().collect();
            decide(&sample)?
        } else {
            decide(pixels)?
        };
        let fit = refine(pixels, &decision.model)?;
        if pixels.len() <= CURVED_SAMPLE {
            return Some(fit);
        }
        // One round of outlier rejection (points beyond 3 predicted sigmas: pixels of an
        // adjoining part that grew in smoothly), then refit.
        let kept: Vec<u32> = pixels
            .iter()
            .copied()
            .filter(|&q| {
                let x = self.cloud.point(q as usize);
                let d = fit.model.distance(&x);
                d * d <= 9.0 * self.var_perp(q as usize, &fit.model.normal_at(&x))
            })
            .collect();
        if kept.len() * 100 < pixels.len() * 99 && kept.len() >= pixels.len() / 2 {
            return refine(&kept, &fit.model).or(Some(fit));
        }
        Some(fit)
    }

    /// Lowest-order accepted model: (model, full curved fit if curved).
    fn classify(
        &self,
        pixels: &[u32],
        m: &Moments,
        try_curved: bool,
    ) -> Option<(SurfaceModel, Option<SurfaceFit>)> {
        let (n, d, rms, exp) = m.plane(&self.cloud.origin, self.params.residual_floor_m)?;
        if rms <= self.params.model_accept_factor * exp {
            return Some((
                SurfaceModel::Plane {
                    normal: n,
                    offset_m: d,
                },
                None,
            ));
        }
        if !try_curved {
            return None;
        }
        let fit = self.curved_fit(pixels)?;
        Some((fit.model, Some(fit)))
    }

    /// True when the plane of the moments `m` is seen edge-on: the cosine of its incidence at
    /// the centroid (`|n . c| / |c|`, the scanner at the origin) is below that of
    /// `max_incidence_angle_rad`, beyond which phase 1 treats range changes as steps. Such a
    /// "plane" is the points of a scan line (a column of one azimuth lies in a plane through
    /// the scanner), not a surface.
    fn edge_on(&self, m: &Moments) -> bool {
        let Some((_, d, _, _)) = m.plane(&self.cloud.origin, self.params.residual_floor_m) else {
            return false;
        };
        let c = m.s / m.n + self.cloud.origin;
        d.abs() < self.params.max_incidence_angle_rad.cos() * c.norm()
    }

    #[inline]
    fn var_perp(&self, p: usize, n: &Vector3<f64>) -> f64 {
        self.var_perp_ray(p, n, &self.cloud.ray(p))
    }

    /// [`Ctx::var_perp`] with the pixel's ray given.
    #[inline]
    fn var_perp_ray(&self, p: usize, n: &Vector3<f64>, ray: &Vector3<f64>) -> f64 {
        let s = self.cloud.sigma_m(p) * n.dot(ray);
        s * s + self.params.residual_floor_m * self.params.residual_floor_m
    }

    /// The point and ray of the valid pixel `p` in row `i` ([`Cloud::point_ray_at`]: from its
    /// range, one image read instead of two).
    #[inline(always)]
    fn point_ray(&self, p: usize, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        self.cloud
            .point_ray_at(self.frame.range_m[p], i, p - i * self.frame.width)
    }

    /// True when the range jumps between the 4-neighbours `p` and `q` (the reference of
    /// [`Ctx::jump_to`] and the smooth test's flag).
    #[cfg(test)]
    fn jump_between(&self, p: usize, q: usize) -> bool {
        let w = self.frame.width;
        let (a, b) = if p < q { (p, q) } else { (q, p) };
        if b == a + 1 && a / w == b / w {
            self.local.jump_right[a]
        } else if b == a + w {
            self.local.jump_down[a]
        } else {
            true
        }
    }

    #[inline]
    fn neighbours(&self, p: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.frame.width, self.frame.height);
        let (i, j) = (p / w, p % w);
        [
            (j > 0).then(|| p.wrapping_sub(1)),
            (j + 1 < w).then_some(p + 1),
            (i > 0).then(|| p.wrapping_sub(w)),
            (i + 1 < h).then_some(p + w),
        ]
        .into_iter()
        .flatten()
    }

    /// The 4-neighbours of pixel `p` in row `i` (left, right, up, down) that pass `keep`, each
    /// with its row, written to the front of `out`; returns how many. The jump flag between
    /// `p` and one of them is [`Ctx::jump_to`], read only where a caller needs it (most
    /// neighbours are passed over before: taken already, or unlabelled).
    #[inline(always)]
    fn neighbours_where(
        &self,
        p: usize,
        i: usize,
        keep: impl Fn(usize) -> bool,
        out: &mut [(usize, usize); 4],
    ) -> usize {
        let (w, h) = (self.frame.width, self.frame.height);
        let j = p - i * w;
        let mut n = 0;
        let near = [
            (j > 0, p.wrapping_sub(1), i),
            (j + 1 < w, p + 1, i),
            (i > 0, p.wrapping_sub(w), i.wrapping_sub(1)),
            (i + 1 < h, p + w, i + 1),
        ];
        for (inside, q, iq) in near {
            if inside && keep(q) {
                out[n] = (q, iq);
                n += 1;
            }
        }
        n
    }

    /// The jump flag between pixel `p` and its 4-neighbour `q` (as [`Ctx::jump_between`],
    /// without checking that they are neighbours).
    #[inline(always)]
    fn jump_to(&self, p: usize, q: usize) -> bool {
        let w = self.frame.width;
        let (right, down) = (&self.local.jump_right, &self.local.jump_down);
        if q + 1 == p {
            right[q]
        } else if q == p + 1 {
            right[p]
        } else if q + w == p {
            down[q]
        } else {
            down[p]
        }
    }

    /// True when `p` and `q` carry the plane of one fast-path cell of phase 1 (one plane
    /// within noise, no jump: smooth without testing).
    #[inline]
    fn same_plane_cell(&self, p: usize, q: usize) -> bool {
        let c = self.local.plane_cell[p];
        c != 0 && c == self.local.plane_cell[q]
    }

    /// Smooth pairwise connection between two adjacent flat pixels (the flood fill's test in
    /// the reference of [`smooth_components`]).
    #[cfg(test)]
    fn smooth(&self, p: usize, q: usize, cos_tau: f64) -> bool {
        let angle = SmoothAngle::new(cos_tau);
        self.smooth_across(p, q, self.jump_between(p, q), &angle)
    }

    /// [`Ctx::smooth`] with the jump flag between the pixels given (`jump_between(p, q)`).
    #[inline]
    fn smooth_across(&self, p: usize, q: usize, jump: bool, angle: &SmoothAngle) -> bool {
        let cos_tau = angle.cos_tau;
        let (np, nq) = (self.local.normal(p), self.local.normal(q));
        if jump {
            return false;
        }
        let dot = np.dot(&nq);
        if dot < cos_tau {
            // Allow for the noise of the two local normals (3 sigma per axis).
            let tau = angle.tau
                + 3.0
                    * (f64::from(self.local.normal_var_rad2[p])
                        + f64::from(self.local.normal_var_rad2[q]))
                    .sqrt();
            if dot < tau.min(std::f64::consts::FRAC_PI_2).cos() {
                return false;
            }
        }
        let d = self.cloud.point(q) - self.cloud.point(p);
        let k = self.params.grow_distance_sigma_factor;
        let tol2 =
            k * k * (f64::from(self.local.expected_m2[p]) + f64::from(self.local.expected_m2[q]));
        let dp = np.dot(&d);
        let dq = nq.dot(&d);
        dp * dp <= tol2 && dq * dq <= tol2
    }
}

/// The smooth test's normal angle: its cosine `cos_tau`, and `tau = acos(cos_tau)` (clamped
/// to [-1, 1]) computed once, not per pair.
struct SmoothAngle {
    cos_tau: f64,
    tau: f64,
}

impl SmoothAngle {
    fn new(cos_tau: f64) -> Self {
        SmoothAngle {
            cos_tau,
            tau: cos_tau.clamp(-1.0, 1.0).acos(),
        }
    }
}

/// One fast-path cell of phase 1 (pixels carrying one block plane): its rectangle and the
/// moments of its pixels.
#[derive(Clone, Copy, Debug)]
struct Cell {
    r0: u32,
    r1: u32,
    c0: u32,
    c1: u32,
    /// Pixels carrying the cell's id.
    count: u32,
    moments: Moments,
}

impl Cell {
    const EMPTY: Cell = Cell {
        r0: u32::MAX,
        r1: 0,
        c0: u32::MAX,
        c1: 0,
        count: 0,
        moments: Moments::ZERO,
    };

    /// True when the cell's pixels fill its rectangle (always, for phase 1's cells; a cell
    /// that does not is handled pixel by pixel).
    fn solid(&self) -> bool {
        self.count > 0 && self.count == (self.r1 - self.r0) * (self.c1 - self.c0)
    }

    /// The pixels from `q` (in the cell's rectangle, images `w` pixels wide) to the end of
    /// its row of the cell, `q` included.
    fn row_rest(&self, q: usize, w: usize) -> usize {
        (self.c1 as usize).saturating_sub(q % w)
    }
}

/// [`local::seed_key`] of pixel `a`.
#[inline]
fn seed_key(ctx: &Ctx, a: u32) -> u64 {
    let i = a as usize;
    local::seed_key(ctx.local.residual_m2[i], ctx.local.expected_m2[i], a)
}

/// The rectangle of `cell`: rows r0..r1, columns c0..c1.
fn cell_rect(cell: &Cell) -> (usize, usize, usize, usize) {
    (
        cell.r0 as usize,
        cell.r1 as usize,
        cell.c0 as usize,
        cell.c1 as usize,
    )
}

/// The lowest [`seed_key`] of the pixels of `cell`'s rectangle, by brute force.
fn cell_seed_key_scan(ctx: &Ctx, cell: &Cell) -> u64 {
    let (l, w) = (ctx.local, ctx.frame.width);
    local::lowest_seed_key_scan(&l.residual_m2, &l.expected_m2, w, cell_rect(cell))
}

/// [`cell_seed_key_scan`] by [`local::lowest_seed_key`] (without a division per pixel).
fn cell_seed_key_rect(ctx: &Ctx, cell: &Cell) -> u64 {
    let (l, w) = (ctx.local, ctx.frame.width);
    local::lowest_seed_key(&l.residual_m2, &l.expected_m2, w, cell_rect(cell))
}

/// [`cell_seed_key_scan`] of fast-path cell `id` (`cell`): the key phase 1 computed when it
/// fitted the cell, if `cell` has all of that cell's pixels (every solid cell of phase 1's
/// output does), else [`cell_seed_key_rect`].
fn cell_seed_key(ctx: &Ctx, id: u32, cell: &Cell) -> u64 {
    let key = ctx
        .local
        .cell_seed_key(id, cell.count)
        .unwrap_or_else(|| cell_seed_key_rect(ctx, cell));
    debug_assert_eq!(key, cell_seed_key_scan(ctx, cell));
    key
}

/// Plane-seeded region growing inside `pixels` (a smooth component no single model fits):
/// the pieces with their moments (those of [`Ctx::moments`] up to rounding).
///
/// Seeds are taken by increasing normalised residual (ties by pixel index). Pixels of one
/// fast-path cell join without tests, so a piece that reaches a cell takes all of it at once:
/// its moments are added in one step and only its perimeter pixels are searched further; a
/// cell's seed is its pixel of lowest key (the one a per-pixel order would take first).
#[inline(never)]
fn split_planes(
    ctx: &Ctx,
    pixels: &[u32],
    cells: &[Cell],
    cell_key: &mut [u64],
    keyed: &mut Vec<u64>,
    avail: &mut Vec<u8>,
) -> Vec<(Vec<u32>, Moments)> {
    let plane_cell = &ctx.local.plane_cell;
    let solid = |c: u32| c != 0 && cells[c as usize].solid();
    keyed.clear();
    let mut cells_in: Vec<u32> = Vec::new();
    // A solid cell's pixels are all in the component (one union-find node): its key is the
    // lowest of its rectangle, read row by row. `pixels` is in raster order, so a row of a
    // solid cell met at its first column is the next `c1 - c0` entries (checked by the last
    // one: the entries increase), passed over at once.
    let w = ctx.frame.width;
    let mut k = 0;
    while k < pixels.len() {
        let a = pixels[k];
        let c = plane_cell[a as usize];
        if !solid(c) {
            keyed.push(seed_key(ctx, a));
            k += 1;
            continue;
        }
        let slot = &mut cell_key[c as usize];
        if *slot == u64::MAX {
            cells_in.push(c);
            *slot = 0;
        }
        let cell = &cells[c as usize];
        let len = cell.row_rest(a as usize, w).max(1);
        let last = a as usize + len - 1;
        k += if pixels.get(k + len - 1) == Some(&(last as u32)) {
            len
        } else {
            1
        };
    }
    for &c in &cells_in {
        keyed.push(cell_seed_key(ctx, c, &cells[c as usize]));
        cell_key[c as usize] = u64::MAX;
    }
    keyed.sort_unstable();
    // The growth tests and takes pixels in a byte image (1 = in the component, not taken yet):
    // a quarter of the memory of a label image, so that more of it stays in cache while the
    // growth jumps between rows. Every pixel of the component is taken (each is a seed or in
    // a seed's cell), so it is all zero again afterwards.
    avail.resize(ctx.local.states.len(), 0);
    for &q in pixels {
        avail[q as usize] = 1;
    }
    let tau0 = ctx.params.grow_normal_angle_rad;
    let cos_tau = tau0.cos();
    let k = ctx.params.grow_distance_sigma_factor;
    let mut pieces = Vec::new();
    let mut stack = Vec::new();
    let add = |p: usize, (x, ray): (Vector3<f64>, Vector3<f64>), m: &mut MomentSum| {
        m.add(&(x - ctx.cloud.origin), &ray, ctx.cloud.sigma_m(p))
    };
    // Takes pixel q (and its whole cell) into the piece; `xr` gives its point and ray when
    // the test computed them already.
    let take = |q: usize,
                row: usize,
                xr: Option<(Vector3<f64>, Vector3<f64>)>,
                avail: &mut [u8],
                piece: &mut Vec<u32>,
                m: &mut MomentSum,
                stack: &mut Vec<(usize, usize)>| {
        let c = plane_cell[q];
        if solid(c) {
            let cell = &cells[c as usize];
            let (r0, r1, c0, c1) = cell_rect(cell);
            for r in r0..r1 {
                avail[r * w + c0..r * w + c1].fill(0);
                piece.extend((r * w + c0..r * w + c1).map(|p| p as u32));
                if r == r0 || r + 1 == r1 {
                    stack.extend((r * w + c0..r * w + c1).map(|p| (p, r)));
                } else {
                    stack.push((r * w + c0, r));
                    if c1 - c0 > 1 {
                        stack.push((r * w + c1 - 1, r));
                    }
                }
            }
            m.add_moments(&cell.moments);
        } else {
            avail[q] = 0;
            piece.push(q as u32);
            add(q, xr.unwrap_or_else(|| ctx.point_ray(q, row)), m);
            stack.push((q, row));
        }
    };
    for &key in keyed.iter() {
        let seed = key as u32;
        if avail[seed as usize] == 0 {
            continue;
        }
        let s = seed as usize;
        let mut n = ctx.local.normal(s);
        let mut d = n.dot(&ctx.cloud.point(s));
        let mut piece = Vec::new();
        let mut m = MomentSum::default();
        let mut next_refit = 16usize;
        stack.clear();
        take(s, s / w, None, avail, &mut piece, &mut m, &mut stack);
        let mut near = [(0, 0); 4];
        while let Some((p, i)) = stack.pop() {
            let found = ctx.neighbours_where(p, i, |q| avail[q] != 0, &mut near);
            for &(q, iq) in &near[..found] {
                // Taking an earlier neighbour's cell may have taken this one.
                if avail[q] == 0 {
                    continue;
                }
                let mut xr = None;
                if !ctx.same_plane_cell(p, q) {
                    if ctx.jump_to(p, q) {
                        continue;
                    }
                    let (x, ray) = ctx.point_ray(q, iq);
                    xr = Some((x, ray));
                    let dist = n.dot(&x) - d;
                    if dist * dist > k * k * ctx.var_perp_ray(q, &n, &ray) {
                        continue;
                    }
                    let dot = ctx.local.normal(q).dot(&n);
                    if dot < cos_tau {
                        // As in `smooth`: allow for the noise of the local normal (3 sigma per
                        // axis); the piece's plane is fitted to many points, its noise is small.
                        let tau = tau0 + 3.0 * f64::from(ctx.local.normal_var_rad2[q]).sqrt();
                        if dot < tau.min(std::f64::consts::FRAC_PI_2).cos() {
                            continue;
                        }
                    }
                }
                take(q, iq, xr, avail, &mut piece, &mut m, &mut stack);
                if piece.len() >= next_refit {
                    while piece.len() >= next_refit {
                        next_refit *= 2;
                    }
                    if let Some((nn, dd, _, _)) = m.moments().plane(&ctx.cloud.origin, 0.0) {
                        n = nn;
                        d = dd;
                    }
                }
            }
        }
        pieces.push((piece, m.moments()));
    }
    debug_assert!(pixels.iter().all(|&q| avail[q as usize] == 0));
    pieces
}

struct UnionFind(Vec<usize>);
impl UnionFind {
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }
}

/// Contacts keyed by (smaller label, larger label), as [`edge_contacts`] gives them.
type Contacts = BTreeMap<(u32, u32), Vec<Contact>>;

/// Sorts `regions` (made of the old regions `sources[k]`, of `old_len` in all) by their first
/// pixel; returns the new label of every old label (index 0, no region, maps to 0).
fn sort_regions(regions: &mut Vec<Work>, sources: Vec<Vec<usize>>, old_len: usize) -> Vec<u32> {
    let mut order: Vec<usize> = (0..regions.len()).collect();
    order.sort_by_key(|&k| regions[k].first);
    let mut map = vec![0u32; old_len + 1];
    for (new, &k) in order.iter().enumerate() {
        for &o in &sources[k] {
            map[o + 1] = new as u32 + 1;
        }
    }
    let mut slots: Vec<Option<Work>> = std::mem::take(regions).into_iter().map(Some).collect();
    regions.extend(order.iter().filter_map(|&k| slots[k].take()));
    map
}

/// Position of a contact in the sweep of [`edge_contacts`]: the horizontal ones in raster
/// order, then the vertical ones column by column, rows ascending (each by its later pixel,
/// which has at most one contact of each direction).
#[inline]
fn sweep_order(c: &Contact, w: usize) -> (bool, usize, usize) {
    let p = c.a.max(c.b) as usize;
    if c.horizontal {
        (false, 0, p)
    } else {
        (true, p % w, p)
    }
}

/// The contacts of the label image relabelled by `map` (old label -> new label, several old
/// labels may become one): what [`edge_contacts`] gives on the relabelled image, since which
/// pixels are labelled, and so which pixel pairs are consecutive along a row or column, does not
/// change. Contacts within one new label are dropped; `a` is put on the smaller new label; lists
/// of several old pairs are put back in the sweep's order.
fn relabel_contacts(cts: Contacts, map: &[u32], w: usize) -> Contacts {
    let mut out: BTreeMap<(u32, u32), (Vec<Contact>, usize)> = BTreeMap::new();
    for ((la, lb), list) in cts {
        let (na, nb) = (map[la as usize], map[lb as usize]);
        if na == nb {
            continue;
        }
        let (key, swap) = if na < nb {
            ((na, nb), false)
        } else {
            ((nb, na), true)
        };
        let (v, sources) = out.entry(key).or_default();
        *sources += 1;
        if swap {
            v.extend(list.into_iter().map(|c| Contact {
                a: c.b,
                b: c.a,
                ..c
            }));
        } else if v.is_empty() {
            *v = list;
        } else {
            v.extend(list);
        }
    }
    out.into_iter()
        .map(|(k, (mut v, sources))| {
            if sources > 1 {
                v.sort_unstable_by_key(|c| sweep_order(c, w));
            }
            (k, v)
        })
        .collect()
}

#[inline(never)]
fn label_of(regions: &[Work], n: usize, mut labels: Vec<u32>) -> Vec<u32> {
    labels.clear();
    labels.resize(n, 0);
    for (k, r) in regions.iter().enumerate() {
        for &q in &r.pixels {
            labels[q as usize] = k as u32 + 1;
        }
    }
    labels
}

fn make_work(
    ctx: &Ctx,
    pixels: Vec<u32>,
    m: Moments,
    model: SurfaceModel,
    curved: Option<SurfaceFit>,
    facet: bool,
) -> Work {
    let first = pixels.iter().copied().min().unwrap_or(0);
    let _ = ctx;
    Work {
        core: pixels.clone(),
        pixels,
        first,
        moments: m,
        model,
        curved,
        facet,
    }
}

/// A region's core split into the fast-path cells it holds whole and its other pixels (for
/// [`fit_plane_blocks`]).
#[derive(Debug, Default)]
struct CoreBlocks {
    /// Ids of the cells all of whose pixels (those [`smooth_components`] summed into the
    /// cell's moments) are in the core.
    whole: Vec<u32>,
    /// The core's other pixels, in the core's order.
    rest: Vec<u32>,
    /// Core pixels per cell id while splitting (all zero between calls).
    hits: Vec<u32>,
    /// Cells with pixels in the core.
    touched: Vec<u32>,
}

impl CoreBlocks {
    /// The moments of the whole cells of the last split (table `cells`, indexed by id).
    fn moments<'a>(&self, cells: &'a [Cell]) -> Vec<&'a Moments> {
        self.whole
            .iter()
            .map(|&c| &cells[c as usize].moments)
            .collect()
    }

    /// Splits `core` by the cells of `plane_cell` (table `cells`, indexed by id; images `w`
    /// pixels wide).
    fn split(&mut self, core: &[u32], plane_cell: &[u32], cells: &[Cell], w: usize) {
        let Self {
            whole,
            rest,
            hits,
            touched,
        } = self;
        whole.clear();
        rest.clear();
        touched.clear();
        if hits.len() < cells.len() {
            hits.resize(cells.len(), 0);
        }
        // A row of a solid cell is met as consecutive entries (q, q + 1, ...): in a core
        // listed in raster order, and in a piece of the plane split, which takes a solid cell
        // whole, row by row. The entries that continue such a run are counted with its first
        // (read in the list, not looked up in the image: their cell is the first's).
        let mut k = 0;
        while k < core.len() {
            let q = core[k];
            let c = plane_cell[q as usize] as usize;
            if c == 0 || c >= cells.len() {
                rest.push(q);
                k += 1;
                continue;
            }
            let cell = &cells[c];
            let mut t = 1;
            if cell.solid() {
                let len = cell.row_rest(q as usize, w);
                while t < len && core.get(k + t) == Some(&(q + t as u32)) {
                    t += 1;
                }
            }
            if hits[c] == 0 {
                touched.push(c as u32);
            }
            hits[c] += t as u32;
            k += t;
        }
        let mut partial = false;
        for &c in touched.iter() {
            if hits[c as usize] == cells[c as usize].count {
                whole.push(c);
            } else {
                partial = true;
            }
        }
        if partial {
            // The pixels of cells the core holds only in part (not met in phase 1's output,
            // where a cell's pixels are one node of the smooth components) go one by one.
            for &q in core {
                let c = plane_cell[q as usize] as usize;
                if c != 0 && c < cells.len() && hits[c] != cells[c].count {
                    rest.push(q);
                }
            }
        }
        for &c in touched.iter() {
            hits[c as usize] = 0;
        }
    }
}

/// Per-frame buffers of the grouping, kept between frames by [`crate::Segmenter`].
#[derive(Debug, Default)]
pub struct Scratch {
    /// Union-find parents of the smooth-component graph: pixel nodes `0..n`, then one node
    /// per fast-path cell (`n + plane_cell - 1`).
    parent: Vec<u32>,
    /// Component (1-based, 0 = none yet) of each union-find root.
    comp_of_root: Vec<u32>,
    /// Pixels of all components, component after component, each in raster order.
    comp_pixels: Vec<u32>,
    /// `comp_pixels[comp_start[k]..comp_start[k + 1]]` are the pixels of component k + 1.
    comp_start: Vec<u32>,
    /// Moments of each component (index = component, 0 unused).
    comp_moments: Vec<Moments>,
    /// Fast-path cells by id (`plane_cell`; index 0 unused).
    cells: Vec<Cell>,
    /// Lowest seed key per cell while splitting (`u64::MAX` outside of it).
    cell_key: Vec<u64>,
    /// Seed keys of the plane splitting.
    keys: Vec<u64>,
    /// Runs of the components (raster order).
    runs: Vec<Run>,
    /// Moments of each component's pixels outside of cells, while summed.
    comp_sums: Vec<MomentSum>,
    /// Moments of each cell, while summed.
    cell_sums: Vec<MomentSum>,
    /// Component of each cell.
    cell_comp: Vec<u32>,
    /// Per cell: connected to the fast-path cell at its right (while the unions run).
    cell_linked: Vec<bool>,
    /// Per pixel: available to the plane split's growth (all zero between splits).
    avail: Vec<u8>,
    /// Per pixel: in the reclaim's next frontier (all false between its calls).
    in_frontier: Vec<bool>,
    /// Per pixel: in the zone of [`reclaim_patch`] (all false between its calls).
    in_zone: Vec<bool>,
    /// Per pixel: the reclaim round that claimed it (1-based), 0 where not claimed.
    claim_round: Vec<u8>,
    /// Reclaims redone after regions were dropped (counted for the tests).
    #[cfg(test)]
    redos: usize,
    /// Buffers of the label images (see [`Scratch::recycle`]).
    labels: [Vec<u32>; 2],
}

impl Scratch {
    /// Takes back the label image of a [`Grouping`] once it is no longer needed, for the
    /// next frame's grouping.
    pub(crate) fn recycle(&mut self, labels: Vec<u32>) {
        self.labels[1] = labels;
    }
}

#[inline]
fn uf_find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let g = parent[parent[x as usize] as usize];
        parent[x as usize] = g;
        x = g;
    }
    x
}

/// True when none of the eight states is [`STATE_FLAT`] (one test without branches). A fast-path
/// cell's pixels are all flat, so such pixels are in no cell either.
#[inline(always)]
fn no_flat_in_8(states: &[u8]) -> bool {
    const _: () =
        assert!(STATE_FLAT == 1 && STATE_STEP == 3 && STATE_ROOF == 2 && STATE_INVALID == 0);
    let mut b = [0u8; 8];
    b.copy_from_slice(&states[..8]);
    let u = u64::from_ne_bytes(b);
    // A byte is 1 (flat) when its bit 0 is set and its bit 1 is not (states are 0 to 3).
    u & !(u >> 1) & 0x0101_0101_0101_0101 == 0
}

/// A run of consecutive flat pixels of one row in one smooth component: all of one fast-path
/// cell (`cell` its id), or all outside of cells (`cell` 0).
#[derive(Clone, Copy, Debug)]
struct Run {
    start: u32,
    len: u32,
    comp: u32,
    cell: u32,
}

/// The smooth components' union of flat pixel `p` and its right (`q = p + 1`) or lower
/// (`q = p + w`) neighbour (union-find `parent`; pixel nodes `0..n`, then one node per
/// fast-path cell): joined when `q` is flat and the pair passes the smooth test. Returns true
/// when `p` and `q` are connected afterwards. (A function, not a closure, so that it is
/// inlined at its calls.)
#[inline(always)]
fn smooth_join(
    ctx: &Ctx,
    angle: &SmoothAngle,
    n: usize,
    parent: &mut [u32],
    p: usize,
    q: usize,
) -> bool {
    let (states, cells) = (&ctx.local.states, &ctx.local.plane_cell);
    if states[q] != STATE_FLAT {
        return false;
    }
    let (cp, cq) = (cells[p], cells[q]);
    if cp != 0 && cp == cq {
        return true;
    }
    let node = |p: usize, c: u32| -> u32 {
        if c != 0 {
            (n + c as usize - 1) as u32
        } else {
            p as u32
        }
    };
    let (rp, rq) = (uf_find(parent, node(p, cp)), uf_find(parent, node(q, cq)));
    if rp == rq {
        return true;
    }
    let jump = if q == p + 1 {
        ctx.local.jump_right[p]
    } else {
        ctx.local.jump_down[p]
    };
    if ctx.smooth_across(p, q, jump, angle) {
        let (a, b) = if rp < rq { (rp, rq) } else { (rq, rp) };
        parent[b as usize] = a;
        return true;
    }
    false
}

/// Smooth components of flat pixels (step 1 of [`group`]): pixels of one fast-path cell are
/// one node of a union-find (connected without tests, as in the flood fill it replaces);
/// other 4-neighbour pairs of flat pixels are joined when [`Ctx::smooth`] holds. Returns the
/// component of every pixel (1-based, 0 = not flat), numbered by their first pixel in raster
/// order (the flood fill's order), with their pixel lists (raster order within each) and
/// moments in `scratch`.
///
/// # Performance
/// The rows are walked by runs of one cell: inside a run no pair is tested, and the pairs to
/// the row below only where the cell ends there (the unions are in another order than a pixel
/// by pixel walk, which changes the union-find's trees but not its components: a pair is only
/// tested when its pixels are not yet connected; across the border of two fast-path cells, the
/// pairs after the one that connects them are skipped). The numbering pass records the runs of each
/// component, so the pass that lists the pixels and sums the moments (upper triangles only,
/// [`MomentSum`]) reads no state or cell id again.
#[inline(never)]
fn smooth_components(ctx: &Ctx, scratch: &mut Scratch) {
    let (w, h) = (ctx.frame.width, ctx.frame.height);
    let n = w * h;
    let states = &ctx.local.states;
    let cells = &ctx.local.plane_cell;
    let angle = SmoothAngle::new(ctx.params.grow_normal_angle_rad.cos());
    let max_cell = cells.iter().copied().max().unwrap_or(0) as usize;
    let nodes = n + max_cell;
    let parent = &mut scratch.parent;
    parent.clear();
    parent.extend(0..nodes as u32);
    let node = |p: usize| -> u32 {
        let c = cells[p];
        if c != 0 {
            (n + c as usize - 1) as u32
        } else {
            p as u32
        }
    };
    // Fast-path cells already connected to the cell at their right (the cells lie on a grid:
    // each row of a cell has the same right neighbour cell): the remaining pairs across that
    // border are skipped, as their union would change nothing.
    let right_linked = &mut scratch.cell_linked;
    right_linked.clear();
    right_linked.resize(max_cell + 1, false);
    // End (exclusive column) of the run of cell `c` starting at column `j` of the row at `row`.
    let run_end = |row: usize, j: usize, c: u32| {
        let mut e = j + 1;
        while e < w && cells[row + e] == c {
            e += 1;
        }
        e
    };
    // 1. Unions.
    for i in 0..h {
        let row = i * w;
        let mut j = 0;
        while j < w {
            let p = row + j;
            let c = cells[p];
            if c == 0 {
                if states[p] == STATE_FLAT {
                    if j + 1 < w {
                        smooth_join(ctx, &angle, n, parent, p, p + 1);
                    }
                    if i + 1 < h {
                        smooth_join(ctx, &angle, n, parent, p, p + w);
                    }
                    j += 1;
                } else if j + 8 <= w && no_flat_in_8(&states[p..p + 8]) {
                    // Not flat, so in no fast-path cell either: nothing to join.
                    j += 8;
                } else {
                    j += 1;
                }
                continue;
            }
            let e = run_end(row, j, c);
            let run = row + j..row + e;
            if states[run.clone()].iter().all(|&s| s == STATE_FLAT) {
                // Pairs inside the run are of one cell; so are those below it unless the cell
                // ends at this row.
                if e < w {
                    let d = cells[row + e];
                    if d == 0 || !right_linked[c as usize] {
                        let linked = smooth_join(ctx, &angle, n, parent, row + e - 1, row + e);
                        right_linked[c as usize] = linked && d != 0;
                    }
                }
                if i + 1 < h && cells[run.start + w..run.end + w].iter().any(|&d| d != c) {
                    // Below a cell's last row: once it is connected to a cell below, the other
                    // pairs with that cell change nothing.
                    let mut linked_below = 0u32;
                    for p in run {
                        let d = cells[p + w];
                        if d != 0 && d == linked_below {
                            continue;
                        }
                        if smooth_join(ctx, &angle, n, parent, p, p + w) && d != 0 {
                            linked_below = d;
                        }
                    }
                }
            } else {
                // A cell with a pixel that is not flat: pixel by pixel.
                for p in run {
                    if states[p] != STATE_FLAT {
                        continue;
                    }
                    if p + 1 < row + w {
                        smooth_join(ctx, &angle, n, parent, p, p + 1);
                    }
                    if i + 1 < h {
                        smooth_join(ctx, &angle, n, parent, p, p + w);
                    }
                }
            }
            j = e;
        }
    }
    // 2. Numbering by first pixel, and the runs of each component.
    let comp_of_root = &mut scratch.comp_of_root;
    comp_of_root.clear();
    comp_of_root.resize(nodes, 0);
    // counts[c] = pixels of component c (1-based; counts[0] unused).
    let counts = &mut scratch.comp_start;
    counts.clear();
    counts.push(0);
    let runs = &mut scratch.runs;
    runs.clear();
    for i in 0..h {
        let row = i * w;
        let mut j = 0;
        while j < w {
            let p = row + j;
            if states[p] != STATE_FLAT {
                j += if j + 8 <= w && no_flat_in_8(&states[p..p + 8]) {
                    8
                } else {
                    1
                };
                continue;
            }
            let c = cells[p];
            let r = uf_find(parent, node(p)) as usize;
            if comp_of_root[r] == 0 {
                counts.push(0);
                comp_of_root[r] = (counts.len() - 1) as u32;
            }
            let id = comp_of_root[r];
            let mut e = j + 1;
            if c != 0 {
                // The cell's flat pixels (all in the component of its node).
                while e < w && cells[row + e] == c && states[row + e] == STATE_FLAT {
                    e += 1;
                }
            } else {
                while e < w
                    && cells[row + e] == 0
                    && states[row + e] == STATE_FLAT
                    && uf_find(parent, (row + e) as u32) as usize == r
                {
                    e += 1;
                }
            }
            counts[id as usize] += (e - j) as u32;
            runs.push(Run {
                start: p as u32,
                len: (e - j) as u32,
                comp: id,
                cell: c,
            });
            j = e;
        }
    }
    // Exclusive prefix: counts[c] = first slot of component c.
    let mut acc = 0u32;
    for c in counts.iter_mut() {
        let v = *c;
        *c = acc;
        acc += v;
    }
    // 3. Pixel lists and moments, run by run (raster order).
    let pixels = &mut scratch.comp_pixels;
    pixels.clear();
    pixels.resize(acc as usize, 0);
    let comp_sums = &mut scratch.comp_sums;
    comp_sums.clear();
    comp_sums.resize(counts.len(), MomentSum::default());
    let cell_sums = &mut scratch.cell_sums;
    cell_sums.clear();
    cell_sums.resize(max_cell + 1, MomentSum::default());
    let cell_tab = &mut scratch.cells;
    cell_tab.clear();
    cell_tab.resize(max_cell + 1, Cell::EMPTY);
    scratch.cell_key.clear();
    scratch.cell_key.resize(max_cell + 1, u64::MAX);
    // Which component each cell is in (its pixels are all in one).
    let cell_comp = &mut scratch.cell_comp;
    cell_comp.clear();
    cell_comp.resize(max_cell + 1, 0);
    let (points, rays, sigma, origin) = (
        &ctx.cloud.points,
        &ctx.cloud.rays,
        &ctx.cloud.sigma,
        &ctx.cloud.origin,
    );
    for run in runs.iter() {
        let (start, len, c) = (run.start as usize, run.len as usize, run.comp as usize);
        let slot = counts[c] as usize;
        for (k, v) in pixels[slot..slot + len].iter_mut().enumerate() {
            *v = (start + k) as u32;
        }
        counts[c] += len as u32;
        let sums = if run.cell == 0 {
            &mut comp_sums[c]
        } else {
            let id = run.cell as usize;
            let (i, j) = ((start / w) as u32, (start % w) as u32);
            let cell = &mut cell_tab[id];
            cell.r0 = cell.r0.min(i);
            cell.r1 = cell.r1.max(i + 1);
            cell.c0 = cell.c0.min(j);
            cell.c1 = cell.c1.max(j + len as u32);
            cell.count += len as u32;
            cell_comp[id] = c as u32;
            &mut cell_sums[id]
        };
        // Summed in a local copy (kept in registers; the stores of a sum in memory would
        // otherwise chain every pixel's additions to the previous pixel's stores).
        let mut acc = *sums;
        let span = start..start + len;
        for ((x, ray), &s) in points[span.clone()]
            .iter()
            .zip(&rays[span.clone()])
            .zip(&sigma[span])
        {
            acc.add(&(x.cast() - origin), &ray.cast(), f64::from(s));
        }
        *sums = acc;
    }
    let moments = &mut scratch.comp_moments;
    moments.clear();
    moments.extend(comp_sums.iter().map(MomentSum::moments));
    for (id, cell) in cell_tab.iter_mut().enumerate() {
        if cell.count > 0 {
            cell.moments = cell_sums[id].moments();
            let c = cell_comp[id] as usize;
            moments[c] = moments[c].merged(&cell.moments);
        }
    }
    // Now counts[c] is the end of component c, i.e. counts[k] the start of component k + 1
    // for k >= 1; counts[0] = 0 is the start of component 1.
}

/// The region pixel `q` joins in a reclaim round: among its 4-neighbours across no jump with
/// a label (`label_of`: as seen after the previous round), the one whose model `q` is nearest
/// in predicted sigmas, if within `boundary_sigma_factor` (the first of equal ones).
#[inline]
fn claim_of(ctx: &Ctx, regions: &[Work], q: usize, label_of: impl Fn(usize) -> u32) -> Option<u32> {
    let kb = ctx.params.boundary_sigma_factor;
    let i = q / ctx.frame.width;
    let (x, ray) = ctx.point_ray(q, i);
    let mut best: Option<(f64, u32)> = None;
    let mut near = [(0, 0); 4];
    let found = ctx.neighbours_where(q, i, |nb| label_of(nb) != 0, &mut near);
    for &(nb, _) in &near[..found] {
        if ctx.jump_to(q, nb) {
            continue;
        }
        let l = label_of(nb);
        let model = &regions[l as usize - 1].model;
        let dist = model.distance(&x);
        let score = dist * dist / ctx.var_perp_ray(q, &model.normal_at(&x), &ray);
        if score <= kb * kb && best.is_none_or(|(s, _)| score < s) {
            best = Some((score, l));
        }
    }
    best.map(|(_, l)| l)
}

/// Grows the regions into the unlabelled valid pixels next to them for at most `iterations`
/// rounds (step 4 of [`group`]): a pixel joins the neighbouring region whose model it is
/// nearest, in predicted sigmas, when within `boundary_sigma_factor` and across no jump; its
/// index is appended to the region's pixels, `labels` updated and the round (1-based) written
/// to `scratch.claim_round` (0 at every pixel not claimed).
///
/// A round is a synchronous update: the claims are decided from the labels after the round
/// before, then applied; the next round tests the unlabelled neighbours of its claims. So a
/// pixel's label and claim after round t depend only on its own and its 4-neighbours' after
/// round t - 1 (what [`reclaim_patch`] relies on).
#[inline(never)]
fn reclaim(
    ctx: &Ctx,
    regions: &mut [Work],
    labels: &mut [u32],
    iterations: usize,
    scratch: &mut Scratch,
) {
    let n = labels.len();
    let (w, h) = (ctx.frame.width, ctx.frame.height);
    let valid = &ctx.cloud.valid;
    let Scratch {
        in_frontier,
        claim_round: round,
        ..
    } = scratch;
    round.clear();
    round.resize(n, 0);
    // The rounds fit in `round`'s bytes (at most 16 + MAX_WINDOW_RADIUS_PX by the parameters'
    // ranges).
    debug_assert!(iterations <= u8::MAX as usize);
    // Unlabelled valid pixels next to a labelled one, in raster order: row by row, the rows
    // above and below as slices (a row of zeros beyond the image), the test without branches
    // (a labelled pixel, most of them, is not taken whatever its neighbours).
    let mut frontier: Vec<usize> = Vec::new();
    let zeros = vec![0u32; w];
    for i in 0..h {
        let row = &labels[i * w..(i + 1) * w];
        let up = if i > 0 {
            &labels[(i - 1) * w..i * w]
        } else {
            &zeros[..]
        };
        let down = if i + 1 < h {
            &labels[(i + 1) * w..(i + 2) * w]
        } else {
            &zeros[..]
        };
        let vrow = &valid[i * w..(i + 1) * w];
        // Groups of eight pixels (fewer at the row's end) without an unlabelled one with a
        // return (most: inside surfaces or without return) are passed over after one test
        // without branches; the pixels of the other groups are taken one by one.
        for start in (0..w).step_by(8) {
            let end = (start + 8).min(w);
            let open = row[start..end]
                .iter()
                .zip(&vrow[start..end])
                .fold(false, |a, (&l, &v)| a | ((l == 0) & v));
            if !open {
                continue;
            }
            for j in start..end {
                let left = if j > 0 { row[j - 1] } else { 0 };
                let right = if j + 1 < w { row[j + 1] } else { 0 };
                let near = (left | right | up[j] | down[j]) != 0;
                if (row[j] == 0) & vrow[j] & near {
                    frontier.push(i * w + j);
                }
            }
        }
    }
    // All false between calls (each round clears the marks it set).
    in_frontier.resize(n, false);
    let mut st = RoundState::new(labels, round, in_frontier, frontier);
    for t in 1..=iterations {
        let any = st.run(ctx, regions, t, |labels, _, nb| labels[nb], |_| true);
        st.clear_marks();
        if !any {
            break;
        }
    }
}

/// What a reclaim round updates: the labels, claim rounds and frontier marks of the pixels,
/// the frontier, and the round's claims.
struct RoundState<'a> {
    labels: &'a mut [u32],
    round: &'a mut [u8],
    in_frontier: &'a mut [bool],
    frontier: Vec<usize>,
    claims: Vec<(usize, u32)>,
}

impl<'a> RoundState<'a> {
    fn new(
        labels: &'a mut [u32],
        round: &'a mut [u8],
        in_frontier: &'a mut [bool],
        frontier: Vec<usize>,
    ) -> Self {
        RoundState {
            labels,
            round,
            in_frontier,
            frontier,
            claims: Vec::new(),
        }
    }

    /// Reclaim round `t` over the frontier: each pixel's claim ([`claim_of`], its
    /// neighbours' labels as `seen` gives them from the labels and claim rounds), then the
    /// claims applied (labels, claim rounds, the regions' pixel lists) and the next frontier
    /// listed: the unlabelled valid 4-neighbours of the claimed pixels for which `admit`
    /// holds, each once (marked; see [`RoundState::clear_marks`]). Returns false when nothing
    /// was claimed.
    #[inline]
    fn run(
        &mut self,
        ctx: &Ctx,
        regions: &mut [Work],
        t: usize,
        seen: impl Fn(&[u32], &[u8], usize) -> u32,
        admit: impl Fn(usize) -> bool,
    ) -> bool {
        let (labels, round) = (&mut *self.labels, &mut *self.round);
        self.claims.clear();
        for &q in &self.frontier {
            if let Some(l) = claim_of(ctx, regions, q, |nb| seen(labels, round, nb)) {
                self.claims.push((q, l));
            }
        }
        self.frontier.clear();
        for &(q, l) in &self.claims {
            labels[q] = l;
            round[q] = t as u8;
            regions[l as usize - 1].pixels.push(q as u32);
        }
        for &(q, _) in &self.claims {
            for nb in ctx.neighbours(q) {
                if admit(nb) && labels[nb] == 0 && ctx.cloud.valid[nb] && !self.in_frontier[nb] {
                    self.in_frontier[nb] = true;
                    self.frontier.push(nb);
                }
            }
        }
        !self.claims.is_empty()
    }

    /// Clears the marks of the frontier's pixels (once it is complete).
    fn clear_marks(&mut self) {
        for &q in &self.frontier {
            self.in_frontier[q] = false;
        }
    }
}

/// [`reclaim`] redone after regions were dropped: the same labels and the same pixel set per
/// region as a [`reclaim`] from the base labels without the dropped regions gives (`base`
/// renumbered by `base_map`, which maps the dropped ones to 0), computed only where the two
/// can differ.
///
/// On entry `labels` and the claim rounds (`scratch.claim_round`) hold the previous reclaim's
/// result (renumbered for the kept regions, the dropped ones' pixels 0 in `labels`), the kept
/// regions' pixels their base pixels (the first `base_len`) and its claims, and `dropped` the
/// dropped regions' base pixels. As a reclaim round updates each pixel from its 4-neighbourhood
/// (see [`reclaim`]), after t rounds the two runs differ only within 4-neighbour distance t of the
/// dropped base pixels (where the initial labels differ). That zone, up to distance `iterations`,
/// is reset to the renumbered base labels (its claims leave their regions) and its rounds are run
/// again, with the pixels outside it seen as they were after each round of the previous run:
/// labelled once claimed (by their claim round), and putting their unlabelled zone neighbours in the next
/// frontier in the round they were claimed. The regions' pixel lists end in another order than a
/// full reclaim's (their order is not used).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn reclaim_patch(
    ctx: &Ctx,
    regions: &mut [Work],
    base_len: &[usize],
    labels: &mut [u32],
    base: &[u32],
    base_map: &[u32],
    dropped: &[u32],
    iterations: usize,
    scratch: &mut Scratch,
) {
    let n = labels.len();
    let valid = &ctx.cloud.valid;
    let Scratch {
        in_zone,
        in_frontier,
        claim_round: round,
        ..
    } = scratch;
    in_zone.resize(n, false);
    in_frontier.resize(n, false);
    // 1. The zone, in breadth-first layers from the dropped base pixels.
    let mut zone: Vec<usize> = Vec::new();
    for &q in dropped {
        if !in_zone[q as usize] {
            in_zone[q as usize] = true;
            zone.push(q as usize);
        }
    }
    let mut layer = 0..zone.len();
    for _ in 0..iterations {
        for k in layer.clone() {
            for nb in ctx.neighbours(zone[k]) {
                if !in_zone[nb] {
                    in_zone[nb] = true;
                    zone.push(nb);
                }
            }
        }
        layer = layer.end..zone.len();
    }
    // 2. The zone back to its base labels; its claims leave their regions.
    let mut touched = vec![false; regions.len()];
    for &q in &zone {
        if round[q] > 0 {
            if labels[q] != 0 {
                touched[labels[q] as usize - 1] = true;
            }
            round[q] = 0;
        }
        labels[q] = base_map[base[q] as usize];
    }
    for (k, r) in regions.iter_mut().enumerate() {
        if touched[k] {
            let b = base_len[k];
            let mut keep = b;
            for i in b..r.pixels.len() {
                let q = r.pixels[i];
                if !in_zone[q as usize] {
                    r.pixels[keep] = q;
                    keep += 1;
                }
            }
            r.pixels.truncate(keep);
        }
    }
    // 3. The rounds in the zone. Its pixels next to one outside of it, whose claims of the
    // previous run put them in the frontier.
    let rim: Vec<usize> = zone
        .iter()
        .copied()
        .filter(|&q| ctx.neighbours(q).any(|nb| !in_zone[nb]))
        .collect();
    let frontier: Vec<usize> = zone
        .iter()
        .copied()
        .filter(|&q| {
            labels[q] == 0
                && valid[q]
                && ctx
                    .neighbours(q)
                    .any(|nb| round[nb] == 0 && labels[nb] != 0)
        })
        .collect();
    let mut st = RoundState::new(labels, round, in_frontier, frontier);
    for t in 1..=iterations {
        // Labels as after round t - 1: a pixel outside the zone that the previous run claimed
        // in round t or later is unlabelled then (the zone's own claims are all of earlier
        // rounds).
        let seen = |labels: &[u32], round: &[u8], nb: usize| {
            if (round[nb] as usize) < t {
                labels[nb]
            } else {
                0
            }
        };
        st.run(ctx, regions, t, seen, |nb| in_zone[nb]);
        for &q in &rim {
            let claimed_outside = |nb: usize| !in_zone[nb] && st.round[nb] as usize == t;
            if st.labels[q] == 0
                && valid[q]
                && !st.in_frontier[q]
                && ctx.neighbours(q).any(claimed_outside)
            {
                st.in_frontier[q] = true;
                st.frontier.push(q);
            }
        }
        st.clear_marks();
    }
    for &q in &zone {
        in_zone[q] = false;
    }
}

/// Grouping of phase-1 states into surfaces.
pub(crate) fn group(ctx: &Ctx, scratch: &mut Scratch) -> Grouping {
    group_with(ctx, scratch, false)
}

/// [`group`], with the reclaim after dropped regions redone over the whole image when
/// `full_redo` (the reference of [`reclaim_patch`]).
fn group_with(ctx: &Ctx, scratch: &mut Scratch, full_redo: bool) -> Grouping {
    let (w, h) = (ctx.frame.width, ctx.frame.height);
    let n = w * h;
    let p = ctx.params;
    let min_px = p.min_surface_pixels as usize;
    let min_core = p.min_core_pixels.min(p.min_surface_pixels) as usize;

    // 1. Smooth components of flat pixels.
    smooth_components(ctx, scratch);
    let n_comps = scratch.comp_start.len() - 1;

    // 2. Model per component; split the ones no model explains.
    let mut noise_regions = 0u32;
    let mut noise_pix: Vec<u32> = Vec::new();
    let mut regions: Vec<Work> = Vec::new();
    for ci in 0..n_comps {
        let (a, b) = (
            scratch.comp_start[ci] as usize,
            scratch.comp_start[ci + 1] as usize,
        );
        let pix = &scratch.comp_pixels[a..b];
        if pix.len() < min_core {
            noise_regions += 1;
            noise_pix.extend_from_slice(pix);
            continue;
        }
        // A component below min_surface_pixels is a candidate (a small facet whose window
        // straddles its rims, or a face cut by noise into pieces that merge below): a plane or
        // noise, as too few points support a curved model or a split.
        let small = pix.len() < min_px;
        let m = scratch.comp_moments[ci + 1];
        if small && ctx.edge_on(&m) {
            noise_regions += 1;
            noise_pix.extend_from_slice(pix);
            continue;
        }
        if let Some((model, curved)) = ctx.classify(pix, &m, !small) {
            regions.push(make_work(ctx, pix.to_vec(), m, model, curved, false));
            continue;
        }
        if small {
            noise_regions += 1;
            noise_pix.extend_from_slice(pix);
            continue;
        }
        let pieces = split_planes(
            ctx,
            pix,
            &scratch.cells,
            &mut scratch.cell_key,
            &mut scratch.keys,
            &mut scratch.avail,
        );
        for (piece, m) in pieces {
            if piece.len() < min_core || (piece.len() < min_px && ctx.edge_on(&m)) {
                noise_regions += 1;
                noise_pix.extend_from_slice(&piece);
                continue;
            }
            let Some((nrm, d, _, _)) = m.plane(&ctx.cloud.origin, p.residual_floor_m) else {
                noise_regions += 1;
                noise_pix.extend_from_slice(&piece);
                continue;
            };
            regions.push(make_work(
                ctx,
                piece,
                m,
                SurfaceModel::Plane {
                    normal: nrm,
                    offset_m: d,
                },
                None,
                true,
            ));
        }
    }
    regions.sort_by_key(|r| r.first);

    // 3. Merge adjacent regions whose union one model explains (surfaces split by noise, facets
    //    of one curved surface).
    let cos_merge = p.merge_normal_angle_rad.cos();
    // Before boundary pixels are reclaimed, cores are separated by the discontinuity band too.
    let win = ctx.local.window;
    let core_gap = p.adjacency_max_gap_px as usize + 2 * win.hx.max(win.hy) + 1;
    let mut failed: std::collections::BTreeSet<(u32, usize, u32, usize)> = Default::default();
    // The label image of the regions before the merges, the current label of each of its
    // labels, and the contacts of the current regions: a merge relabels the contacts (the
    // pairs of consecutive labelled pixels do not change) instead of a new label image and
    // sweep.
    // The label images live in buffers kept between frames (a fresh one per frame would be
    // faulted in anew whenever the allocator has returned the last one to the system).
    let mut labels = label_of(&regions, n, std::mem::take(&mut scratch.labels[0]));
    let mut current: Vec<u32> = (0..=regions.len() as u32).collect();
    let mut cts = edge_contacts(&labels, &ctx.cloud.valid, w, h, core_gap);
    let jump_test = JumpTest::new(ctx.frame, p);
    loop {
        let mut pairs: Vec<((u32, u32), usize)> = cts
            .iter()
            .filter(|(_, v)| {
                let jumps = jump_test.count(v);
                2 * jumps < v.len()
            })
            .filter(|((a, b), v)| {
                let c = &v[v.len() / 2];
                let (ra, rb) = (&regions[*a as usize - 1], &regions[*b as usize - 1]);
                let na = ra.model.normal_at(&ctx.cloud.point(c.a as usize));
                let nb = rb.model.normal_at(&ctx.cloud.point(c.b as usize));
                na.dot(&nb) >= cos_merge
            })
            .map(|(k, v)| (*k, v.len()))
            .collect();
        pairs.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
        let mut uf = UnionFind((0..regions.len()).collect());
        let mut merged_any = false;
        let mut touched = vec![false; regions.len()];
        let mut new_models: BTreeMap<usize, (Moments, SurfaceModel, Option<SurfaceFit>, bool)> =
            BTreeMap::new();
        for ((a, b), _) in pairs {
            let (a, b) = (a as usize - 1, b as usize - 1);
            if touched[a] || touched[b] {
                continue;
            }
            let (ra, rb) = (&regions[a], &regions[b]);
            let key = (ra.first, ra.core.len(), rb.first, rb.core.len());
            if failed.contains(&key) {
                continue;
            }
            let m = ra.moments.merged(&rb.moments);
            let curved_candidate =
                ra.curved.is_some() || rb.curved.is_some() || (ra.facet && rb.facet);
            let core: Vec<u32> = if curved_candidate {
                ra.core.iter().chain(&rb.core).copied().collect()
            } else {
                Vec::new()
            };
            if let Some((model, curved)) = ctx.classify(&core, &m, curved_candidate) {
                let (ra_root, rb_root) = (uf.find(a), uf.find(b));
                uf.0[rb_root] = ra_root;
                touched[a] = true;
                touched[b] = true;
                new_models.insert(ra_root, (m, model, curved, ra.facet && rb.facet));
                merged_any = true;
            } else {
                failed.insert(key);
            }
        }
        if !merged_any {
            break;
        }
        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for k in 0..regions.len() {
            let r = uf.find(k);
            groups.entry(r).or_default().push(k);
        }
        // The old regions (moved out as they are used) and those each new one is made of.
        let old_len = regions.len();
        let mut old: Vec<Option<Work>> =
            std::mem::take(&mut regions).into_iter().map(Some).collect();
        let mut sources: Vec<Vec<usize>> = Vec::with_capacity(groups.len());
        for (root, members) in groups {
            if members.len() == 1 {
                regions.extend(old[root].take());
                sources.push(members);
                continue;
            }
            let old_of = |m: usize| old[m].as_ref();
            let pixels: Vec<u32> = members
                .iter()
                .filter_map(|&m| old_of(m))
                .flat_map(|r| r.pixels.iter().copied())
                .collect();
            let core: Vec<u32> = members
                .iter()
                .filter_map(|&m| old_of(m))
                .flat_map(|r| r.core.iter().copied())
                .collect();
            let first = members
                .iter()
                .filter_map(|&m| old_of(m))
                .map(|r| r.first)
                .min()
                .unwrap_or(0);
            let Some((moments, model, curved, facet)) = new_models.remove(&root) else {
                // (Not reached: every group of several is a merge with a model.) The other
                // members' pixels lose their label: contacts and labels anew.
                regions.extend(old[root].take());
                sources.push(vec![root]);
                continue;
            };
            regions.push(Work {
                pixels,
                core,
                first,
                moments,
                model,
                curved,
                facet,
            });
            sources.push(members);
        }
        let kept = sources.iter().map(Vec::len).sum::<usize>() == old_len;
        let map = sort_regions(&mut regions, sources, old_len);
        if kept {
            cts = relabel_contacts(cts, &map, w);
            for l in current.iter_mut() {
                *l = map[*l as usize];
            }
        } else {
            labels = label_of(&regions, n, std::mem::take(&mut labels));
            current = (0..=regions.len() as u32).collect();
            cts = edge_contacts(&labels, &ctx.cloud.valid, w, h, core_gap);
        }
    }

    // 3b. Planes split by an occluder: two regions both occluded (step contacts, the other
    //     surface in front) by the same surface, whose union is one accepted plane.
    loop {
        let mut occluded_by: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (&(a, b), v) in &cts {
            let jumps = jump_test.count(v);
            if 2 * jumps <= v.len() || v.len() < p.min_edge_pixels as usize {
                continue;
            }
            let a_front = v
                .iter()
                .filter(|c| ctx.frame.range_m[c.a as usize] < ctx.frame.range_m[c.b as usize])
                .count();
            let (front, back) = if 2 * a_front >= v.len() {
                (a, b)
            } else {
                (b, a)
            };
            occluded_by.entry(front).or_default().push(back);
        }
        let mut merged = None;
        'search: for backs in occluded_by.values() {
            for (x, &a) in backs.iter().enumerate() {
                for &b in &backs[x + 1..] {
                    let (ra, rb) = (&regions[a as usize - 1], &regions[b as usize - 1]);
                    let (
                        SurfaceModel::Plane { normal: na, .. },
                        SurfaceModel::Plane { normal: nb, .. },
                    ) = (ra.model, rb.model)
                    else {
                        continue;
                    };
                    if na.dot(&nb) < cos_merge || cts.contains_key(&(a.min(b), a.max(b))) {
                        continue;
                    }
                    let m = ra.moments.merged(&rb.moments);
                    if let Some((model, _)) = ctx.classify(&[], &m, false) {
                        merged = Some((a as usize - 1, b as usize - 1, m, model));
                        break 'search;
                    }
                }
            }
        }
        let Some((a, b, m, model)) = merged else {
            break;
        };
        let old_len = regions.len();
        let rb = regions.remove(b);
        let ra = &mut regions[a];
        ra.pixels.extend_from_slice(&rb.pixels);
        ra.core.extend_from_slice(&rb.core);
        ra.first = ra.first.min(rb.first);
        ra.moments = m;
        ra.model = model;
        // (a < b: the backs of a front are in ascending order.)
        let sources = (0..regions.len())
            .map(|k| match k {
                k if k == a => vec![a, b],
                k if k < b => vec![k],
                k => vec![k + 1],
            })
            .collect();
        let map = sort_regions(&mut regions, sources, old_len);
        cts = relabel_contacts(cts, &map, w);
        for l in current.iter_mut() {
            *l = map[*l as usize];
        }
    }

    // 4. Reclaim boundary pixels (non-flat, or noise) that fit a neighbouring surface, growing
    //    from the surfaces' frontiers; then the size test on the final regions. A region below
    //    min_surface_pixels is noise, and the boundary pixels it took go back to the others:
    //    the reclaim is redone from the flat cores without it.
    let mut base_labels = labels;
    let mut labels = std::mem::take(&mut scratch.labels[1]);
    labels.clear();
    if current.iter().enumerate().any(|(k, &l)| l != k as u32) {
        // Relabelled and copied in one pass.
        labels.extend(base_labels.iter_mut().map(|l| {
            *l = current[*l as usize];
            *l
        }));
    } else {
        labels.extend_from_slice(&base_labels);
    }
    let mut base_len: Vec<usize> = regions.iter().map(|r| r.pixels.len()).collect();
    let growth = p.boundary_growth_px as usize + win.extra_px;
    reclaim(ctx, &mut regions, &mut labels, growth, scratch);
    // Each pass drops at least one region; after the third redo, the few left below the size
    // (that lost boundary pixels to a neighbour grown through a dropped one) are dropped
    // without another reclaim.
    let mut dropped: Vec<u32> = Vec::new();
    // The current label of each label of `base_labels` (0 once its region is dropped).
    let mut base_map: Vec<u32> = (0..=regions.len() as u32).collect();
    for pass in 0..4 {
        if regions.iter().all(|r| r.pixels.len() >= min_px) {
            break;
        }
        let redo = pass < 3;
        let mut new_label = vec![0u32; regions.len() + 1];
        let mut kept: Vec<Work> = Vec::with_capacity(regions.len());
        let mut kept_len: Vec<usize> = Vec::with_capacity(regions.len());
        dropped.clear();
        for (k, r) in regions.into_iter().enumerate() {
            if r.pixels.len() < min_px {
                noise_regions += 1;
                noise_pix.extend_from_slice(&r.pixels[..base_len[k]]);
                dropped.extend_from_slice(&r.pixels[..base_len[k]]);
                continue;
            }
            kept.push(r);
            kept_len.push(base_len[k]);
            new_label[k + 1] = kept.len() as u32;
        }
        regions = kept;
        base_len = kept_len;
        for l in labels.iter_mut() {
            *l = new_label[*l as usize];
        }
        if !redo {
            break;
        }
        for m in base_map.iter_mut() {
            *m = new_label[*m as usize];
        }
        #[cfg(test)]
        {
            scratch.redos += 1;
        }
        if full_redo {
            for (r, &b) in regions.iter_mut().zip(&base_len) {
                r.pixels.truncate(b);
            }
            for (l, &b) in labels.iter_mut().zip(&base_labels) {
                *l = base_map[b as usize];
            }
            reclaim(ctx, &mut regions, &mut labels, growth, scratch);
        } else {
            reclaim_patch(
                ctx,
                &mut regions,
                &base_len,
                &mut labels,
                &base_labels,
                &base_map,
                &dropped,
                growth,
                scratch,
            );
        }
    }
    for r in &mut regions {
        r.first = r.pixels.iter().copied().min().unwrap_or(r.first);
    }

    // 5. Final fits with covariances (planes: weighted least squares on the core; the
    //    fast-path cells wholly in a core by their moments, see `fit_plane_blocks`).
    let mut out: Vec<Region> = Vec::with_capacity(regions.len());
    let mut keep = vec![0u32; regions.len()];
    let mut blocks = CoreBlocks::default();
    for (k, r) in regions.into_iter().enumerate() {
        let fit = match r.curved {
            Some(f) => Some(f),
            None => {
                let n0 = r.model.normal_at(&Vector3::zeros());
                blocks.split(&r.core, &ctx.local.plane_cell, &scratch.cells, w);
                let cell_moments = blocks.moments(&scratch.cells);
                // The points and rays from the ranges (the other pixels of a core are
                // scattered over the point and ray images, out of cache at 640x480).
                let pixels = blocks.rest.iter().map(|&q| {
                    let q = q as usize;
                    let (x, ray) = ctx.point_ray(q, (q as u32 / w as u32) as usize);
                    (x, ray, ctx.cloud.sigma_m(q))
                });
                fit_plane_blocks_of(
                    pixels,
                    blocks.rest.len(),
                    &cell_moments,
                    &ctx.cloud.origin,
                    &r.moments,
                    &n0,
                    p.residual_floor_m,
                )
            }
        };
        match fit {
            Some(fit) => {
                out.push(Region {
                    pixels: r.pixels,
                    first: r.first,
                    core: r.core,
                    fit,
                });
                keep[k] = out.len() as u32;
            }
            None => {
                noise_regions += 1;
                noise_pix.extend_from_slice(&r.pixels);
            }
        }
    }
    // (Every region kept, as a rule: then the labels stand as they are.)
    if keep.iter().enumerate().any(|(k, &l)| l != k as u32 + 1) {
        for l in labels.iter_mut() {
            if *l != 0 {
                *l = keep[*l as usize - 1];
            }
        }
    }
    let noise_pixels = noise_pix
        .iter()
        .filter(|&&q| labels[q as usize] == 0)
        .count() as u32;
    scratch.labels[0] = base_labels;
    Grouping {
        labels,
        regions: out,
        noise_regions,
        noise_pixels,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::fit::fit_plane_blocks;
    use crate::frame;
    use crate::local::jump_threshold;
    use crate::synthetic::{Camera, Primitive, Scene, render};
    use rand::SeedableRng;

    /// The box on a wall with a strut (the bench scene) and a large cylinder (a smooth
    /// component no single plane fits, which plane splitting cuts into strips).
    fn scenes() -> Vec<Scene> {
        let mut a = Scene::box_on_wall();
        a.primitives.push(Primitive::Cylinder {
            base: Vector3::new(-1.5, -1.0, 3.5),
            axis: Vector3::new(0.3, 1.0, 0.1).normalize(),
            radius_m: 0.12,
            length_m: 2.5,
            id: 30,
        });
        let axis = Vector3::new(1.0, 0.2, 0.1).normalize();
        let b = Scene {
            primitives: vec![Primitive::Cylinder {
                base: Vector3::new(0.0, 0.0, 3.0) - axis * 2.0,
                axis,
                radius_m: 0.8,
                length_m: 4.0,
                id: 1,
            }],
        };
        vec![a, b]
    }

    fn cameras() -> Vec<Camera> {
        [(256, 256), (640, 480)]
            .into_iter()
            .map(|(w, h)| Camera {
                width: w,
                height: h,
                fov_az_rad: 0.7 * w as f64 / h as f64,
                fov_el_rad: 0.7,
                ..Camera::default()
            })
            .collect()
    }

    /// Runs `f` on the phase-1 result of every scene and camera.
    fn for_each_frame(mut f: impl FnMut(&Ctx)) {
        for (k, scene) in scenes().iter().enumerate() {
            for cam in cameras() {
                let mut rng = rand::rngs::StdRng::seed_from_u64(k as u64 + 3);
                with_phase1(&render(scene, &cam, &mut rng).frame, &mut f);
            }
        }
    }

    /// Runs `f` on the phase-1 result of `fr` with the default parameters.
    fn with_phase1(fr: &RangeFrame, f: &mut impl FnMut(&Ctx)) {
        let params = SegmentationParams::default();
        let cloud = frame::back_project(fr);
        let lf = local::local_fits(fr, &cloud, &params);
        f(&Ctx {
            frame: fr,
            cloud: &cloud,
            local: &lf,
            params: &params,
        });
    }

    /// The smooth components as a label image (component k + 1 at the pixels of its list).
    fn component_image(ctx: &Ctx, scratch: &mut Scratch) -> Vec<u32> {
        smooth_components(ctx, scratch);
        let mut comp = vec![0u32; ctx.local.states.len()];
        for k in 0..scratch.comp_start.len() - 1 {
            let (a, b) = (scratch.comp_start[k], scratch.comp_start[k + 1]);
            for &q in &scratch.comp_pixels[a as usize..b as usize] {
                comp[q as usize] = k as u32 + 1;
            }
        }
        comp
    }

    /// Reference: the per-pixel flood fill that the union-find replaced, components numbered
    /// by their first pixel in raster order.
    fn flood_components(ctx: &Ctx) -> Vec<u32> {
        let n = ctx.frame.width * ctx.frame.height;
        let cos_tau = ctx.params.grow_normal_angle_rad.cos();
        let mut comp = vec![0u32; n];
        let mut tag = 0;
        let mut stack = Vec::new();
        for s in 0..n {
            if ctx.local.states[s] != STATE_FLAT || comp[s] != 0 {
                continue;
            }
            tag += 1;
            comp[s] = tag;
            stack.push(s);
            while let Some(a) = stack.pop() {
                for b in ctx.neighbours(a) {
                    if comp[b] == 0
                        && ctx.local.states[b] == STATE_FLAT
                        && (ctx.same_plane_cell(a, b) || ctx.smooth(a, b, cos_tau))
                    {
                        comp[b] = tag;
                        stack.push(b);
                    }
                }
            }
        }
        comp
    }

    fn moments_of(ctx: &Ctx, pixels: &[u32]) -> Moments {
        let mut m = Moments::default();
        for &p in pixels {
            let p = p as usize;
            m.add(
                &(ctx.cloud.point(p) - ctx.cloud.origin),
                &ctx.cloud.ray(p),
                ctx.cloud.sigma_m(p),
            );
        }
        m
    }

    /// Equal up to the rounding of sums in another order: for the first moment, relative to
    /// the sum of the magnitudes `sum |x - o| <= sqrt(n tr(ss))` (the sum itself is near zero,
    /// the origin being the points' mean), by `1e-10`, above the worst-case `n eps` = 2.6e-11
    /// of recursive summation of 2.3e5 terms.
    fn close(a: &Moments, b: &Moments) -> bool {
        let scale = 1.0 + b.ss.norm() + b.rr.norm();
        let magnitude = (b.n * b.ss.trace()).max(0.0).sqrt();
        a.n == b.n
            && (a.s - b.s).norm() <= 1e-9 * (1.0 + b.s.norm()) + 1e-10 * magnitude
            && (a.ss - b.ss).norm() <= 1e-9 * scale
            && (a.rr - b.rr).norm() <= 1e-9 * scale
    }

    #[test]
    fn two_group_spread_ratio_laws() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        use rand_distr::{Distribution, StandardNormal};
        // Uniform arc of 1.2 rad (a cylinder's normals): 1.2533 (S/8) / (S/2) = 0.313; the
        // projection on the chord is not quite uniform (sin), 0.02 allows it and 2000 samples.
        let arc: Vec<Vector3<f64>> = (0..2000)
            .map(|k| {
                let t = -0.6 + 1.2 * (k as f64 + 0.5) / 2000.0;
                Vector3::new(t.sin(), 0.0, -t.cos())
            })
            .collect();
        let r = two_group_spread_ratio(&arc);
        assert!((r - 0.313).abs() < 0.02, "arc {r}");
        // Two clusters (150 and 60 normals, 90 deg apart, sigma 0.05 rad per axis): s / D =
        // 0.05 / (pi / 2) = 0.032 within 30 % (sampling of 60).
        let mut two = Vec::new();
        for (n, base) in [
            (150, Vector3::new(0.0, 0.0, -1.0)),
            (60, Vector3::new(-1.0, 0.0, 0.0)),
        ] {
            for _ in 0..n {
                let e: [f64; 3] = [0, 1, 2].map(|_| StandardNormal.sample(&mut rng));
                two.push((base + Vector3::from(e) * 0.05).normalize());
            }
        }
        let r = two_group_spread_ratio(&two);
        let law = 0.05 / std::f64::consts::FRAC_PI_2;
        assert!((r - law).abs() < 0.3 * law, "clusters {r} vs {law}");
        // Too few to split.
        assert!(two_group_spread_ratio(&arc[..5]).is_infinite());
    }

    #[test]
    fn union_find_components_are_the_flood_fill_components() {
        for_each_frame(|ctx| {
            let mut scratch = Scratch::default();
            let comp = component_image(ctx, &mut scratch);
            assert_eq!(comp, flood_components(ctx));
            // Pixel lists in raster order, and their moments.
            for k in 0..scratch.comp_start.len() - 1 {
                let pix = &scratch.comp_pixels
                    [scratch.comp_start[k] as usize..scratch.comp_start[k + 1] as usize];
                assert!(pix.windows(2).all(|x| x[0] < x[1]));
                assert!(pix.iter().all(|&p| comp[p as usize] == k as u32 + 1));
                assert!(close(&scratch.comp_moments[k + 1], &moments_of(ctx, pix)));
            }
        });
    }

    /// The split of a core into whole cells and other pixels equals a pixel-by-pixel count
    /// (cells in order of first appearance, the other pixels in the core's order) for the
    /// cores of the grouping and for the same cores reordered: sorted, reversed, shuffled, and
    /// with one entry of each run of a cell row moved to the end (runs that look like a row's
    /// start and end but are interrupted must not be counted as whole rows).
    #[test]
    fn core_block_splits_equal_pixel_by_pixel_counts() {
        use rand::seq::SliceRandom;
        let reference = |core: &[u32], plane_cell: &[u32], cells: &[Cell]| {
            let mut hits = vec![0u32; cells.len()];
            let mut order = Vec::new();
            for &q in core {
                let c = plane_cell[q as usize] as usize;
                if c != 0 && c < cells.len() {
                    if hits[c] == 0 {
                        order.push(c as u32);
                    }
                    hits[c] += 1;
                }
            }
            let whole_cell = |c: usize| c != 0 && c < cells.len() && hits[c] == cells[c].count;
            let whole: Vec<u32> = order
                .iter()
                .copied()
                .filter(|&c| whole_cell(c as usize))
                .collect();
            let mut rest: Vec<u32> = core
                .iter()
                .copied()
                .filter(|&q| {
                    let c = plane_cell[q as usize] as usize;
                    c == 0 || c >= cells.len()
                })
                .collect();
            rest.extend(core.iter().copied().filter(|&q| {
                let c = plane_cell[q as usize] as usize;
                c != 0 && c < cells.len() && !whole_cell(c)
            }));
            (whole, rest)
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut checked = 0;
        for_each_frame(|ctx| {
            let mut scratch = Scratch::default();
            let grouping = group(ctx, &mut scratch);
            let (plane_cell, w) = (&ctx.local.plane_cell, ctx.frame.width);
            let mut blocks = CoreBlocks::default();
            for r in &grouping.regions {
                let mut sorted = r.core.clone();
                sorted.sort_unstable();
                let reversed: Vec<u32> = r.core.iter().rev().copied().collect();
                let mut shuffled = r.core.clone();
                shuffled.shuffle(&mut rng);
                // The second entry of every run of consecutive pixels moved to the end.
                let mut interrupted = Vec::new();
                let mut moved = Vec::new();
                for (k, &q) in sorted.iter().enumerate() {
                    if k > 0
                        && sorted[k - 1] + 1 == q
                        && (k < 2 || sorted[k - 2] + 1 != sorted[k - 1])
                    {
                        moved.push(q);
                    } else {
                        interrupted.push(q);
                    }
                }
                interrupted.extend(moved);
                for core in [&r.core, &sorted, &reversed, &shuffled, &interrupted] {
                    blocks.split(core, plane_cell, &scratch.cells, w);
                    let (whole, rest) = reference(core, plane_cell, &scratch.cells);
                    assert_eq!(blocks.whole, whole);
                    assert_eq!(blocks.rest, rest);
                    assert!(blocks.hits.iter().all(|&h| h == 0));
                    checked += usize::from(!whole.is_empty());
                }
            }
        });
        assert!(checked >= 20, "only {checked} cores with whole cells");
    }

    /// A core that holds a cell only in part (not met in phase 1's output: a cell's pixels are
    /// one node of the smooth components) passes that cell's pixels one by one; the split is
    /// still a partition of the core.
    #[test]
    fn cells_held_in_part_go_pixel_by_pixel() {
        let mut checked = 0;
        for_each_frame(|ctx| {
            let mut scratch = Scratch::default();
            let grouping = group(ctx, &mut scratch);
            let mut blocks = CoreBlocks::default();
            for r in grouping.regions.iter().filter(|r| r.core.len() > 500) {
                blocks.split(
                    &r.core,
                    &ctx.local.plane_cell,
                    &scratch.cells,
                    ctx.frame.width,
                );
                let Some(&c) = blocks.whole.first() else {
                    continue;
                };
                let whole_before = blocks.whole.len();
                // Drop one pixel of cell c from the core.
                let dropped = r
                    .core
                    .iter()
                    .position(|&q| ctx.local.plane_cell[q as usize] == c)
                    .unwrap();
                let mut core = r.core.clone();
                core.remove(dropped);
                blocks.split(
                    &core,
                    &ctx.local.plane_cell,
                    &scratch.cells,
                    ctx.frame.width,
                );
                assert_eq!(blocks.whole.len(), whole_before - 1);
                assert!(!blocks.whole.contains(&c));
                let in_rest = blocks
                    .rest
                    .iter()
                    .filter(|&&q| ctx.local.plane_cell[q as usize] == c)
                    .count();
                assert_eq!(in_rest as u32, scratch.cells[c as usize].count - 1);
                let mut parts = blocks.rest.clone();
                for &d in &blocks.whole {
                    parts.extend(
                        core.iter()
                            .filter(|&&q| ctx.local.plane_cell[q as usize] == d),
                    );
                }
                parts.sort_unstable();
                core.sort_unstable();
                assert_eq!(parts, core);
                assert!(blocks.hits.iter().all(|&h| h == 0));
                checked += 1;
            }
        });
        assert!(checked >= 4, "only {checked} cores checked");
    }

    /// The unions skip the pairs across a border between two fast-path cells only once the
    /// cells are connected. Pixels of the cells are moved along their rays after phase 1 (so
    /// the cells stay) so that the first pair of each border fails, and the components must
    /// still be the flood fill's, connected through the border's later pairs:
    /// 1. the top-left pixel of every cell with a cell at its left, by 5 cm: the first pair
    ///    with the left cell, and with the cell above, fails;
    /// 2. the whole left column of those cells by 5 cm and its top pixel by 10 cm: every pair
    ///    with the left cell fails, so the cells connect only through their borders with the
    ///    cells above and below, whose first pair fails.
    #[test]
    fn cell_borders_connect_through_their_later_pairs() {
        let params = SegmentationParams::default();
        let scene = Scene::box_on_wall();
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let fr = render(&scene, &Camera::default(), &mut rng).frame;
        let lf = local::local_fits(&fr, &frame::back_project(&fr), &params);
        let (w, n) = (fr.width, fr.width * fr.height);
        let cell = |q: usize| lf.plane_cell[q];
        // Pixels in a cell's left column with a cell at their left, and the column's top one.
        let left_column = |q: usize| {
            !q.is_multiple_of(w) && cell(q) != 0 && cell(q - 1) != 0 && cell(q - 1) != cell(q)
        };
        let top = |q: usize| left_column(q) && (q < w || cell(q - w) != cell(q));
        let cos_tau = params.grow_normal_angle_rad.cos();
        for scenario in 0..2 {
            let mut cloud = frame::back_project(&fr);
            let mut moved = 0usize;
            for q in 0..n {
                let shift = match scenario {
                    0 if top(q) => 0.05,
                    1 if top(q) => 0.10,
                    1 if left_column(q) => 0.05,
                    _ => continue,
                };
                cloud.points[q] += cloud.rays[q] * shift;
                moved += 1;
            }
            assert!(
                moved > 100,
                "scenario {scenario}: only {moved} pixels moved"
            );
            let ctx = Ctx {
                frame: &fr,
                cloud: &cloud,
                local: &lf,
                params: &params,
            };
            // The pairs with the left cell fail at the moved pixels.
            let failed = (0..n)
                .filter(|&q| left_column(q) && !ctx.smooth(q - 1, q, cos_tau))
                .count();
            // (Every moved pixel has a cell at its left: one border pair each.)
            assert!(
                failed * 10 >= moved * 9,
                "scenario {scenario}: {failed} of {moved} border pairs fail"
            );
            let mut scratch = Scratch::default();
            let comp = component_image(&ctx, &mut scratch);
            assert_eq!(comp, flood_components(&ctx), "scenario {scenario}");
            // The wall is still one large component, not cut along cell rows or columns.
            let largest = (1..scratch.comp_start.len())
                .map(|k| scratch.comp_start[k] - scratch.comp_start[k - 1])
                .max()
                .unwrap_or(0);
            assert!(
                largest > 5000,
                "scenario {scenario}: largest component {largest} px"
            );
        }
    }

    /// Relabelled contacts are the contacts of the relabelled image (merges of neighbours,
    /// labels renumbered in reverse so that pairs swap their sides), in the same order.
    #[test]
    fn relabelled_contacts_are_the_contacts_of_the_relabelled_image() {
        let mut merged_lists = 0usize;
        for_each_frame(|ctx| {
            let (w, h) = (ctx.frame.width, ctx.frame.height);
            let mut scratch = Scratch::default();
            let comp = component_image(ctx, &mut scratch);
            let k = scratch.comp_start.len() as u32 - 1;
            for gap in [0usize, 9] {
                let cts = edge_contacts(&comp, &ctx.cloud.valid, w, h, gap);
                // Labels 2m - 1 and 2m become one; new labels in reverse order.
                let map: Vec<u32> = (0..=k)
                    .map(|l| {
                        if l == 0 {
                            0
                        } else {
                            k.div_ceil(2) - (l - 1) / 2
                        }
                    })
                    .collect();
                let relabelled: Vec<u32> = comp.iter().map(|&l| map[l as usize]).collect();
                let fresh = edge_contacts(&relabelled, &ctx.cloud.valid, w, h, gap);
                merged_lists += fresh.len();
                let fast = relabel_contacts(cts, &map, w);
                assert_eq!(format!("{fast:?}"), format!("{fresh:?}"), "gap {gap}");
            }
        });
        assert!(
            merged_lists > 10,
            "too few contacts to compare ({merged_lists})"
        );
    }

    /// `neighbours_where` gives the 4-neighbours inside the image that pass its filter, in the
    /// order left, right, up, down, each with its row, and `jump_to` the flag `jump_between`
    /// gives for each (both values occur).
    #[test]
    fn filtered_neighbours_and_their_jump_flags_follow_the_images() {
        let (mut jumps, mut smooth) = (0usize, 0usize);
        for_each_frame(|ctx| {
            let w = ctx.frame.width;
            let valid = &ctx.cloud.valid;
            let mut near = [(0, 0); 4];
            for p in 0..valid.len() {
                let i = p / w;
                let keep = |q: usize| valid[q] && !q.is_multiple_of(3);
                let found = ctx.neighbours_where(p, i, keep, &mut near);
                let want: Vec<(usize, usize)> = ctx
                    .neighbours(p)
                    .filter(|&q| keep(q))
                    .map(|q| (q, q / w))
                    .collect();
                assert_eq!(&near[..found], &want[..], "at pixel {p}");
                for &(q, _) in &want {
                    let jump = ctx.jump_between(p, q);
                    assert_eq!(ctx.jump_to(p, q), jump, "pixels {p}, {q}");
                    if valid[p] {
                        if jump {
                            jumps += 1;
                        } else {
                            smooth += 1;
                        }
                    }
                }
            }
        });
        assert!(jumps > 10 && smooth > 10, "{jumps} jumps, {smooth} without");
    }

    /// The jump test of a contact is the threshold rule: the range difference across it
    /// against `jump_threshold` at the nearer range, with both sigmas and the pitch of the
    /// contact's direction at its first pixel, over gap + 1 pixels (the reference written out
    /// with `pixel_pitch_rad`); both outcomes occur on the scenes' contacts.
    #[test]
    fn contact_jumps_follow_the_threshold_rule() {
        let (mut jumps, mut smooth) = (0usize, 0usize);
        for_each_frame(|ctx| {
            let (fr, p) = (ctx.frame, ctx.params);
            let (w, h) = (fr.width, fr.height);
            let mut scratch = Scratch::default();
            let comp = component_image(ctx, &mut scratch);
            let test = JumpTest::new(fr, p);
            for gap in [0usize, 3] {
                for c in edge_contacts(&comp, &ctx.cloud.valid, w, h, gap)
                    .values()
                    .flatten()
                {
                    let (a, b) = (c.a as usize, c.b as usize);
                    let (ra, rb) = (f64::from(fr.range_m[a]), f64::from(fr.range_m[b]));
                    let (paz, pel) = fr.pixel_pitch_rad(a / w, a % w);
                    let pitch = if c.horizontal { paz } else { pel };
                    let (sa, sb) = (fr.sigma(a), fr.sigma(b));
                    let t = jump_threshold(p, ra.min(rb), sa, sb, pitch, c.gap as f64 + 1.0);
                    let want = (ra - rb).abs() > t;
                    assert_eq!(test.is_jump(c), want, "contact {c:?}");
                    assert_eq!(contact_is_jump(fr, p, c), want, "contact {c:?}");
                    if want {
                        jumps += 1;
                    } else {
                        smooth += 1;
                    }
                }
            }
        });
        assert!(
            jumps > 10 && smooth > 10,
            "{jumps} jumps, {smooth} smooth contacts"
        );
    }

    #[test]
    fn cell_at_once_splitting_agrees_with_per_pixel_splitting() {
        let mut split_any = false;
        for_each_frame(|ctx| {
            let mut scratch = Scratch::default();
            smooth_components(ctx, &mut scratch);
            // A table of empty cells: every pixel is taken one by one (the reference).
            let no_cells = vec![Cell::EMPTY; scratch.cells.len()];
            for k in 0..scratch.comp_start.len() - 1 {
                let pix = scratch.comp_pixels
                    [scratch.comp_start[k] as usize..scratch.comp_start[k + 1] as usize]
                    .to_vec();
                if pix.len() < 1000 {
                    continue;
                }
                let (mut keys, mut avail) = (Vec::new(), Vec::new());
                let fast = split_planes(
                    ctx,
                    &pix,
                    &scratch.cells,
                    &mut scratch.cell_key,
                    &mut keys,
                    &mut avail,
                );
                // Every pixel of the component was taken: the availability image is all zero.
                assert!(avail.iter().all(|&a| a == 0));
                assert!(scratch.cell_key.iter().all(|&k| k == u64::MAX));
                let mut no_key = vec![u64::MAX; no_cells.len()];
                let slow = split_planes(ctx, &pix, &no_cells, &mut no_key, &mut keys, &mut avail);
                // Both partition the component; the moments are those of the pixels.
                for pieces in [&fast, &slow] {
                    let mut all: Vec<u32> = pieces.iter().flat_map(|(p, _)| p.clone()).collect();
                    all.sort_unstable();
                    assert_eq!(all, pix);
                    for (p, m) in pieces.iter() {
                        assert!(close(m, &moments_of(ctx, p)));
                    }
                }
                split_any |= slow.len() > 1;
                // Pixels whose fast piece is the reference piece holding most of its pixels.
                let mut slow_of = std::collections::HashMap::new();
                for (i, (p, _)) in slow.iter().enumerate() {
                    for &q in p {
                        slow_of.insert(q, i);
                    }
                }
                let mut agree = 0usize;
                for (p, _) in &fast {
                    let mut votes = std::collections::HashMap::new();
                    for q in p {
                        *votes.entry(slow_of[q]).or_insert(0usize) += 1;
                    }
                    agree += votes.values().copied().max().unwrap_or(0);
                }
                if agree as f64 >= 0.99 * pix.len() as f64 {
                    continue;
                }
                // Where the cut is arbitrary (strips of a cylinder) the pieces differ, but
                // they cover as many pixels with accepted planes and are of a like number
                // (pieces of at least min_surface_pixels). Measured on the 0.8 m cylinder:
                // 21 vs 23 pieces, planar pixels 15866 vs 12881 (256x256); 40 vs 27 pieces,
                // 31822 vs 18497 (640x480).
                let stats = |v: &[(Vec<u32>, Moments)]| {
                    let f = ctx.params.model_accept_factor;
                    let big: Vec<_> = v
                        .iter()
                        .filter(|(p, _)| p.len() >= ctx.params.min_surface_pixels as usize)
                        .collect();
                    let planar: usize = big
                        .iter()
                        .filter(|(_, m)| {
                            m.plane(&ctx.cloud.origin, ctx.params.residual_floor_m)
                                .is_some_and(|(_, _, rms, exp)| rms <= f * exp)
                        })
                        .map(|(p, _)| p.len())
                        .sum();
                    (big.len() as f64, planar as f64)
                };
                let ((nf, pf), (ns, ps)) = (stats(&fast), stats(&slow));
                assert!(
                    nf <= 2.0 * ns + 2.0 && ns <= 2.0 * nf + 2.0 && pf >= 0.9 * ps,
                    "pieces {nf} vs {ns}, planar pixels {pf} vs {ps}"
                );
            }
        });
        assert!(split_any, "no scene exercised the splitting");
    }

    /// A cell's seed key by its highest predicted variance is the lowest key of its pixels
    /// (the brute-force scan), on every solid cell of the test scenes, with ties made on
    /// purpose (two pixels of one variance; two variances one f32 step apart whose keys round
    /// to one f32), and with the scan's fallback (unequal residuals); and the seeds of the
    /// splitting are those of every pixel and cell. A key filter on `e >= e* (1 - 1e-12)` misses the rounding tie
    /// (the test fails with it).
    #[test]
    fn cell_seed_keys_are_the_lowest_pixel_keys() {
        let mut cells_seen = 0usize;
        for_each_frame(|ctx| {
            let mut scratch = Scratch::default();
            smooth_components(ctx, &mut scratch);
            for (id, cell) in scratch.cells.iter().enumerate().filter(|(_, c)| c.solid()) {
                let scan = cell_seed_key_scan(ctx, cell);
                assert_eq!(cell_seed_key_rect(ctx, cell), scan);
                // Phase 1's key, for the whole cell it fitted.
                assert_eq!(ctx.local.cell_seed_key(id as u32, cell.count), Some(scan));
                cells_seen += 1;
            }
            // The seeds of each component (left sorted in `keys`): every pixel outside solid
            // cells, and each solid cell's lowest key (the row runs of cells passed over).
            for k in 0..scratch.comp_start.len() - 1 {
                let pix = scratch.comp_pixels
                    [scratch.comp_start[k] as usize..scratch.comp_start[k + 1] as usize]
                    .to_vec();
                let mut keys = Vec::new();
                split_planes(
                    ctx,
                    &pix,
                    &scratch.cells,
                    &mut scratch.cell_key,
                    &mut keys,
                    &mut Vec::new(),
                );
                let solid = |q: u32| {
                    let c = ctx.local.plane_cell[q as usize] as usize;
                    c != 0 && scratch.cells[c].solid()
                };
                let mut want: Vec<u64> = pix
                    .iter()
                    .filter(|&&q| !solid(q))
                    .map(|&q| seed_key(ctx, q))
                    .collect();
                let mut ids: Vec<u32> = pix
                    .iter()
                    .filter(|&&q| solid(q))
                    .map(|&q| ctx.local.plane_cell[q as usize])
                    .collect();
                ids.dedup();
                ids.sort_unstable();
                ids.dedup();
                want.extend(
                    ids.iter()
                        .map(|&c| cell_seed_key_scan(ctx, &scratch.cells[c as usize])),
                );
                want.sort_unstable();
                assert_eq!(keys, want, "component {}", k + 1);
            }
        });
        assert!(cells_seen > 100, "only {cells_seen} solid cells");
        // Ties: a cell whose later pixels share the highest variance, or sit one f32 step of
        // the key below it; and a cell with one residual changed (the scan decides).
        let mut fr = None;
        for_each_frame(|ctx| {
            if fr.is_none() {
                fr = Some((ctx.frame.clone(), ctx.cloud.clone(), ctx.local.clone()));
            }
        });
        let Some((frame, cloud, local)) = fr else {
            panic!("no frame");
        };
        let params = SegmentationParams::default();
        let mut scratch = Scratch::default();
        let ctx = Ctx {
            frame: &frame,
            cloud: &cloud,
            local: &local,
            params: &params,
        };
        smooth_components(&ctx, &mut scratch);
        let Some(cell) = scratch.cells.iter().find(|c| c.solid()).copied() else {
            panic!("no solid cell");
        };
        let w = frame.width;
        let at = |r: u32, c: u32| r as usize * w + c as usize;
        let (first, second) = (at(cell.r0 + 1, cell.c0 + 2), at(cell.r1 - 1, cell.c1 - 1));
        for case in 0..3 {
            let mut lf = local.clone();
            let e_max = (cell.r0..cell.r1)
                .flat_map(|r| (cell.c0..cell.c1).map(move |c| (r, c)))
                .map(|(r, c)| lf.expected_m2[at(r, c)])
                .fold(f32::NEG_INFINITY, f32::max);
            let l3 = lf.residual_m2[first];
            let key = |e: f32| ((f64::from(l3) / f64::from(e)) as f32).to_bits();
            match case {
                0 => {
                    lf.expected_m2[first] = 2.0 * e_max;
                    lf.expected_m2[second] = 2.0 * e_max;
                }
                1 => {
                    // `second` gets the highest variance, `first` (earlier in raster order)
                    // the next lower f32, with the same key: such a pair is searched between
                    // two and four times the cell's highest variance.
                    let top = (0..1000)
                        .map(|k| 2.0 * e_max * (1.0 + 1e-3 * k as f32))
                        .find(|&t| key(t.next_down()) == key(t))
                        .expect("a variance one f32 step below another with the same key");
                    lf.expected_m2[second] = top;
                    lf.expected_m2[first] = top.next_down();
                }
                _ => lf.residual_m2[second] *= 0.5,
            }
            let ctx = Ctx {
                frame: &frame,
                cloud: &cloud,
                local: &lf,
                params: &params,
            };
            let key = cell_seed_key_rect(&ctx, &cell);
            assert_eq!(key, cell_seed_key_scan(&ctx, &cell), "case {case}");
            let want = if case == 2 { second } else { first };
            assert_eq!(key as u32 as usize, want, "case {case}");
        }
    }

    /// The final plane fits take the fast-path cells a core holds whole by their moments: the
    /// split is a partition of the core (whole cells' pixels and the rest), and the fits are
    /// the per-pixel weighted fits within a small fraction of their own standard deviations
    /// (a cell's pixels get the weight of its mean predicted variance; their sigmas and rays
    /// change little across a cell, so the weights differ at second order). Measured: at most
    /// 0.015 sigma on the scanner frame at 640x480 for cores of 1000 pixels or more.
    #[test]
    fn cell_block_plane_fits_agree_with_per_pixel_fits() {
        let mut checked = 0usize;
        let mut scanner = None;
        let mut run = |ctx: &Ctx| {
            let mut scratch = Scratch::default();
            let grouping = group(ctx, &mut scratch);
            let mut blocks = CoreBlocks::default();
            for r in &grouping.regions {
                let SurfaceModel::Plane { normal, offset_m } = r.fit.model else {
                    continue;
                };
                blocks.split(
                    &r.core,
                    &ctx.local.plane_cell,
                    &scratch.cells,
                    ctx.frame.width,
                );
                // A partition of the core, the whole cells with all their pixels.
                let mut parts = blocks.rest.clone();
                for &c in &blocks.whole {
                    let cell = &scratch.cells[c as usize];
                    let inside: Vec<u32> = r
                        .core
                        .iter()
                        .copied()
                        .filter(|&q| ctx.local.plane_cell[q as usize] == c)
                        .collect();
                    assert_eq!(inside.len() as u32, cell.count);
                    parts.extend(inside);
                }
                parts.sort_unstable();
                let mut core = r.core.clone();
                core.sort_unstable();
                assert_eq!(parts, core);
                assert!(blocks.hits.iter().all(|&h| h == 0));
                if r.core.len() < 1000 {
                    continue;
                }
                let m = moments_of(ctx, &r.core);
                let cell_moments = blocks.moments(&scratch.cells);
                let (cloud, floor) = (ctx.cloud, ctx.params.residual_floor_m);
                let (pts, rays, sig, o) = (&cloud.points, &cloud.rays, &cloud.sigma, &cloud.origin);
                let by_cells = fit_plane_blocks(
                    &blocks.rest,
                    &cell_moments,
                    pts,
                    rays,
                    sig,
                    o,
                    &m,
                    &normal,
                    floor,
                )
                .unwrap();
                let by_pixels =
                    crate::fit::fit_plane_pixels(&r.core, pts, rays, sig, o, &m, &normal, floor)
                        .unwrap();
                let plane = |f: &SurfaceFit| match f.model {
                    SurfaceModel::Plane { normal, offset_m } => (normal, offset_m),
                    _ => unreachable!("a plane fit gives a plane"),
                };
                let ((na, da), (nb, db)) = (plane(&by_cells), plane(&by_pixels));
                let cov = &by_pixels.covariance;
                let sigma_n = (cov[(0, 0)] + cov[(1, 1)] + cov[(2, 2)]).sqrt();
                let sigma_d = cov[(3, 3)].sqrt();
                assert!(
                    na.angle(&nb) <= 0.05 * sigma_n && (da - db).abs() <= 0.05 * sigma_d,
                    "{} px: normals {:.2e} rad (sigma {sigma_n:.2e}), offsets {:.2e} m (sigma {sigma_d:.2e}) apart",
                    r.core.len(),
                    na.angle(&nb),
                    da - db,
                );
                assert_eq!(by_cells.points, by_pixels.points);
                // The region's own fit is the cells' fit (from the normal before it).
                assert!(normal.angle(&na) <= sigma_n && (offset_m - da).abs() <= sigma_d);
                checked += 1;
            }
        };
        for_each_frame(&mut run);
        if let Some(fr) = crate::eval_scanner::docking_approach_frame(640, 480) {
            with_phase1(&fr, &mut run);
            scanner = Some(());
        }
        assert!(scanner.is_some(), "the scanner frame could not be rendered");
        assert!(checked >= 10, "only {checked} large planes checked");
    }

    #[test]
    fn patched_reclaim_equals_full_reclaim() {
        // Law: the reclaim redone after regions were dropped, in the zone where it can differ
        // only (`reclaim_patch`), gives what a reclaim over the whole image from the base
        // labels without them gives: the same labels, and per region the same pixel set (in
        // another order), core and fit.
        let mut redos = 0;
        let mut frames = 0;
        let mut run = |ctx: &Ctx| {
            let mut patched_scratch = Scratch::default();
            let patched = group_with(ctx, &mut patched_scratch, false);
            let full = group_with(ctx, &mut Scratch::default(), true);
            redos += patched_scratch.redos;
            frames += 1;
            assert_eq!(patched.labels, full.labels);
            assert_eq!(patched.noise_regions, full.noise_regions);
            assert_eq!(patched.noise_pixels, full.noise_pixels);
            assert_eq!(patched.regions.len(), full.regions.len());
            for (a, b) in patched.regions.iter().zip(&full.regions) {
                let (mut pa, mut pb) = (a.pixels.clone(), b.pixels.clone());
                pa.sort_unstable();
                pb.sort_unstable();
                assert_eq!(pa, pb);
                assert_eq!(a.first, b.first);
                assert_eq!(a.core, b.core);
                assert_eq!(format!("{:?}", a.fit), format!("{:?}", b.fit));
            }
        };
        for_each_frame(&mut run);
        for t in [300.0, 450.0] {
            let params = scanner_driver::ScannerParams {
                width: 640,
                height: 480,
                ..scanner_driver::ScannerParams::default()
            };
            if let Some(fr) = crate::eval_scanner::scenario_frame("docking_approach", params, t) {
                with_phase1(&fr, &mut run);
            }
        }
        assert!(frames >= 6, "only {frames} frames");
        // The docking frames drop regions after the first reclaim (the patch is exercised).
        assert!(redos >= 1, "no reclaim was redone");
    }
}
