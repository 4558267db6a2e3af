//! VISTA phase 1: local plane estimates and the state-labelled map.
//!
//! For every pixel the points of its (2h+1)^2 window are fitted by a plane in O(1) per pixel:
//! the first and second moments of the window come from separable box sums (a row prefix sum,
//! then a ring of 2h+1 row sums), the plane normal is the eigenvector of the smallest eigenvalue
//! of the window's scatter matrix (closed form), and that eigenvalue is the mean squared
//! point-to-plane residual. The paper's rule is applied to it: **flat** where the points fit the
//! local plane within the range-noise model, otherwise a discontinuity — **step** where the range
//! jumps inside the window, **roof** where it does not; **invalid** where there is no return.

// Channel-by-channel and pixel-by-pixel index loops over parallel arrays read best as such.
#![allow(clippy::needless_range_loop)]

use crate::SegmentationParams;
use crate::frame::{Cloud, RangeFrame};
use nalgebra::Vector3;

/// State code of a pixel without a return (mono8 value 0).
pub const STATE_INVALID: u8 = 0;
/// State code of a flat pixel: its window fits a plane within noise (mono8 value 1).
pub const STATE_FLAT: u8 = 1;
/// State code of a roof (orientation) discontinuity (mono8 value 2).
pub const STATE_ROOF: u8 = 2;
/// State code of a step (range) discontinuity (mono8 value 3): the window's plane fit fails and
/// the window holds a range jump (a jump to "no return" counts). A valid pixel whose window has
/// fewer than `min_window_points` returns is a step too. Silhouette pixels whose valid
/// neighbours do fit a plane are flat.
pub const STATE_STEP: u8 = 3;

const CH: usize = 12;

/// Largest window radius per axis [px] (the limit of `window_radius_px`).
pub const MAX_WINDOW_RADIUS_PX: usize = 7;

/// The local plane-fit window of one frame: (2 hx + 1) columns by (2 hy + 1) rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Window {
    /// Half width [px].
    pub hx: usize,
    /// Half height [px].
    pub hy: usize,
    /// Fewest valid points for a fit (`min_window_points` scaled by the window's area).
    pub min_points: usize,
    /// Pixels the window grew beyond `window_radius_px` (the larger of the two axes).
    pub extra_px: usize,
}

impl Window {
    /// The window of `frame`: per axis `max(window_radius_px, round(window_half_angle_rad /
    /// mean pitch))`, at most [`MAX_WINDOW_RADIUS_PX`].
    pub fn of(frame: &RangeFrame, params: &SegmentationParams) -> Window {
        let h0 = params.window_radius_px as usize;
        let mean_pitch = |v: &[f64]| {
            if v.len() < 2 {
                return f64::INFINITY;
            }
            ((v[v.len() - 1] - v[0]) / (v.len() - 1) as f64).abs()
        };
        let radius = |pitch: f64| {
            let r = params.window_half_angle_rad / pitch;
            if r.is_finite() && r > h0 as f64 {
                (r.round() as usize).clamp(h0, MAX_WINDOW_RADIUS_PX.max(h0))
            } else {
                h0
            }
        };
        let hx = radius(mean_pitch(&frame.column_azimuth_rad));
        let hy = radius(mean_pitch(&frame.row_elevation_rad));
        let area = ((2 * hx + 1) * (2 * hy + 1)) as f64 / ((2 * h0 + 1) * (2 * h0 + 1)) as f64;
        Window {
            hx,
            hy,
            min_points: (params.min_window_points as f64 * area).ceil() as usize,
            extra_px: hx.max(hy) - h0,
        }
    }
}

/// Per-pixel result of phase 1 (empty by default: [`local_fits_into`] fills it). Read through
/// its accessors: the images are not to be modified, since a later [`local_fits_into`] on the
/// same value relies on what the earlier one left in them.
#[derive(Clone, Debug, Default)]
pub struct LocalFits {
    /// The window used.
    pub(crate) window: Window,
    /// State of every pixel (`STATE_*`).
    pub(crate) states: Vec<u8>,
    /// Unit normal of the local plane, towards the sensor (zero where no fit). Stored as f32,
    /// like the three images below: the fits are computed in f64, and their rounding to f32
    /// (6e-8 relative) is far below their noise, while the per-pixel outputs are half the
    /// memory traffic of phase 1 and of the later stages that read them.
    pub(crate) normals: Vec<Vector3<f32>>,
    /// Mean squared residual of the local plane fit [m^2] (infinite where no fit).
    pub(crate) residual_m2: Vec<f32>,
    /// Predicted point-to-plane variance of one point in the window [m^2], floor included.
    pub(crate) expected_m2: Vec<f32>,
    /// Variance of the local normal's direction per tangent axis [rad^2], from the noise model:
    /// `expected / (count * lambda_2)`.
    pub(crate) normal_var_rad2: Vec<f32>,
    /// True where pixel p has a range jump to its right neighbour (or to no return).
    pub(crate) jump_right: Vec<bool>,
    /// Same for the lower neighbour.
    pub(crate) jump_down: Vec<bool>,
    /// 1 + index of the fast-path cell whose block plane pixel p carries, 0 where the pixel was
    /// fitted alone (two pixels with the same non-zero value lie on one plane, no jump between).
    pub(crate) plane_cell: Vec<u32>,
    /// The cells whose pixels hold the values of "no fit" since an earlier call (see
    /// [`BlankCells`]).
    blank: BlankCells,
    /// Per fast-path cell id (index 0 unused): the lowest [`seed_key`] of its pixels and their
    /// number, computed while the cell's outputs are in cache. Valid for the ids in
    /// `plane_cell` only (the other entries are left from earlier calls).
    cell_seed: Vec<CellSeed>,
}

/// The lowest [`seed_key`] of a fast-path cell's pixels, and how many pixels it has.
#[derive(Clone, Copy, Debug, Default)]
struct CellSeed {
    key: u64,
    pixels: u32,
}

/// Which cells of the outputs hold the values of "no fit" (of a cell without any return) from
/// the call that wrote them, so that the next call of [`local_fits_into`] on the same buffers
/// need not write them again where the cell is still without return (most of a hemispheric
/// raster around a small target). Valid for the image size, cell size and residual floor of
/// `key` only: any other call clears it.
#[derive(Clone, Debug, Default)]
struct BlankCells {
    /// Width, height, cell size [px] and `residual_floor_m^2` bits of the call that wrote it.
    key: (usize, usize, usize, u64),
    /// Per cell (row-major over the grid of cells): true where every pixel holds "no fit".
    cells: Vec<bool>,
}

impl LocalFits {
    /// The lowest [`seed_key`] of the pixels of fast-path cell `id`, if it has `pixels` pixels
    /// (a caller that holds all of the cell's pixels gets it; one that holds a part, or asks
    /// for an id without pixels, gets `None`).
    pub(crate) fn cell_seed_key(&self, id: u32, pixels: u32) -> Option<u64> {
        let seed = self.cell_seed.get(id as usize)?;
        (id != 0 && seed.pixels == pixels).then_some(seed.key)
    }

    /// The window used.
    pub fn window(&self) -> Window {
        self.window
    }

    /// State of every pixel (`STATE_*`).
    pub fn states(&self) -> &[u8] {
        &self.states
    }

    /// Unit normal of the local plane, towards the sensor (zero where no fit). Stored as f32,
    /// like the three images below: the fits are computed in f64, and their rounding to f32
    /// (6e-8 relative) is far below their noise, while the per-pixel outputs are half the
    /// memory traffic of phase 1 and of the later stages that read them.
    pub fn normals(&self) -> &[Vector3<f32>] {
        &self.normals
    }

    /// Mean squared residual of the local plane fit [m^2] (infinite where no fit).
    pub fn residual_m2(&self) -> &[f32] {
        &self.residual_m2
    }

    /// Predicted point-to-plane variance of one point in the window [m^2], floor included.
    pub fn expected_m2(&self) -> &[f32] {
        &self.expected_m2
    }

    /// Variance of the local normal's direction per tangent axis [rad^2], from the noise model:
    /// `expected / (count * lambda_2)`.
    pub fn normal_var_rad2(&self) -> &[f32] {
        &self.normal_var_rad2
    }

    /// True where pixel p has a range jump to its right neighbour (or to no return).
    pub fn jump_right(&self) -> &[bool] {
        &self.jump_right
    }

    /// Same for the lower neighbour.
    pub fn jump_down(&self) -> &[bool] {
        &self.jump_down
    }

    /// 1 + index of the fast-path cell whose block plane pixel p carries, 0 where the pixel was
    /// fitted alone (two pixels with the same non-zero value lie on one plane, no jump between).
    pub fn plane_cell(&self) -> &[u32] {
        &self.plane_cell
    }

    /// The local normal of pixel `p` in f64.
    #[inline(always)]
    pub fn normal(&self, p: usize) -> Vector3<f64> {
        self.normals[p].cast()
    }
}

/// Range-jump threshold between two neighbouring valid pixels [m]: the largest of the jump a
/// surface at `max_incidence_angle_rad` makes over `pixels` pixels of `pitch_rad`, the noise
/// bound `step_jump_sigma_factor * sqrt(s1^2 + s2^2)` and `step_min_jump_m`.
#[inline]
pub fn jump_threshold(
    p: &SegmentationParams,
    r: f64,
    s1: f64,
    s2: f64,
    pitch_rad: f64,
    pixels: f64,
) -> f64 {
    jump_threshold_tan(
        p,
        p.max_incidence_angle_rad.tan(),
        r,
        s1,
        s2,
        pitch_rad,
        pixels,
    )
}

#[inline]
pub(crate) fn jump_threshold_tan(
    p: &SegmentationParams,
    tan_max: f64,
    r: f64,
    s1: f64,
    s2: f64,
    pitch_rad: f64,
    pixels: f64,
) -> f64 {
    let geometric = r * pitch_rad * pixels * tan_max;
    let noise2 = p.step_jump_sigma_factor * p.step_jump_sigma_factor * (s1 * s1 + s2 * s2);
    let t = geometric.max(p.step_min_jump_m);
    if t * t >= noise2 { t } else { noise2.sqrt() }
}

/// A plane from the window moments `[n, Σx, Σy, Σz, Σxx, Σxy, Σxz, Σyy, Σyz, Σzz, Σσ², ..]`:
/// the smallest and middle covariance eigenvalues about the mean, the normal (facing the scanner, against
/// `ray`) and the residual variance the noise model predicts, `mean σ² cos² i + floor2`.
struct MomentPlane {
    l3: f64,
    l2: f64,
    normal: Vector3<f64>,
    expected_m2: f64,
}

impl MomentPlane {
    fn fit(m: &[f64], ray: &Vector3<f64>, floor2: f64) -> Option<Self> {
        let inv = 1.0 / m[0];
        let mean = Vector3::new(m[1] * inv, m[2] * inv, m[3] * inv);
        let (l3, l2, mut normal) = smallest_eigen_fast(
            m[4] * inv - mean.x * mean.x,
            m[5] * inv - mean.x * mean.y,
            m[6] * inv - mean.x * mean.z,
            m[7] * inv - mean.y * mean.y,
            m[8] * inv - mean.y * mean.z,
            m[9] * inv - mean.z * mean.z,
            ray,
        )?;
        if normal.dot(ray) > 0.0 {
            normal = -normal;
        }
        let cosi = normal.dot(ray);
        Some(MomentPlane {
            l3,
            l2,
            normal,
            expected_m2: m[10] * inv * cosi * cosi + floor2,
        })
    }
}

/// The upper triangle (00, 01, 02, 11, 12, 22) of the adjugate of the symmetric matrix
/// `[a00 a01 a02; . a11 a12; . . a22]`.
#[inline(always)]
fn adjugate(a00: f64, a01: f64, a02: f64, a11: f64, a12: f64, a22: f64) -> [f64; 6] {
    [
        a11 * a22 - a12 * a12,
        a02 * a12 - a01 * a22,
        a01 * a12 - a02 * a11,
        a00 * a22 - a02 * a02,
        a01 * a02 - a00 * a12,
        a00 * a11 - a01 * a01,
    ]
}

/// Smallest eigenvalue and its unit eigenvector, plus the middle eigenvalue, of a symmetric
/// positive semi-definite 3x3 matrix, by two steps of inverse iteration with the adjugate
/// started from `guess` (for a local plane fit: the pixel's ray, close to the normal). The
/// eigenvalue is the Rayleigh quotient, an upper bound that is exact when the smallest
/// eigenvalue is well separated (a flat window). `None` if the matrix has rank below 2.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn smallest_eigen_fast(
    a00: f64,
    a01: f64,
    a02: f64,
    a11: f64,
    a12: f64,
    a22: f64,
    guess: &Vector3<f64>,
) -> Option<(f64, f64, Vector3<f64>)> {
    let [j00, j01, j02, j11, j12, j22] = adjugate(a00, a01, a02, a11, a12, a22);
    let mul = |v: &Vector3<f64>| {
        Vector3::new(
            j00 * v.x + j01 * v.y + j02 * v.z,
            j01 * v.x + j11 * v.y + j12 * v.z,
            j02 * v.x + j12 * v.y + j22 * v.z,
        )
    };
    // Two steps, normalised once (the adjugate's entries are products of two covariances: for
    // point windows of metres to millimetres, J^2 g stays far from under- and overflow).
    let v1 = mul(guess);
    let n1 = v1.norm_squared();
    if n1.is_nan() || n1 <= 0.0 {
        return None;
    }
    let mut v = mul(&v1);
    let n2 = v.norm_squared();
    if n2.is_nan() || n2 <= 0.0 || !n2.is_finite() {
        return None;
    }
    v *= 1.0 / n2.sqrt();
    let l3 = (a00 * v.x * v.x
        + a11 * v.y * v.y
        + a22 * v.z * v.z
        + 2.0 * (a01 * v.x * v.y + a02 * v.x * v.z + a12 * v.y * v.z))
        .max(0.0);
    let tr = a00 + a11 + a22;
    let m2 = j00 + j11 + j22;
    let s = (tr - l3).max(0.0);
    let prod = (m2 - l3 * s).max(0.0);
    let disc = (s * s - 4.0 * prod).max(0.0);
    let l2 = 0.5 * (s - disc.sqrt());
    Some((l3, l2, v))
}

/// Smallest eigenvalue and its unit eigenvector, plus the middle eigenvalue, of the symmetric
/// matrix `[a00 a01 a02; . a11 a12; . . a22]` (closed form, Smith 1961).
#[inline]
pub fn smallest_eigen(
    a00: f64,
    a01: f64,
    a02: f64,
    a11: f64,
    a12: f64,
    a22: f64,
) -> (f64, f64, Vector3<f64>) {
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let b00 = a00 - q;
    let b11 = a11 - q;
    let b22 = a22 - q;
    let p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1;
    if p2 <= 1e-300 {
        return (q, q, Vector3::z());
    }
    let p = (p2 / 6.0).sqrt();
    let det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l1 = q + 2.0 * p * phi.cos();
    let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l2 = 3.0 * q - l1 - l3;
    let r0 = Vector3::new(a00 - l3, a01, a02);
    let r1 = Vector3::new(a01, a11 - l3, a12);
    let r2 = Vector3::new(a02, a12, a22 - l3);
    let c0 = r0.cross(&r1);
    let c1 = r0.cross(&r2);
    let c2 = r1.cross(&r2);
    let (n0, n1, n2) = (c0.norm_squared(), c1.norm_squared(), c2.norm_squared());
    let (c, nn) = if n0 >= n1 && n0 >= n2 {
        (c0, n0)
    } else if n1 >= n2 {
        (c1, n1)
    } else {
        (c2, n2)
    };
    let v = if nn > 0.0 {
        c / nn.sqrt()
    } else {
        Vector3::z()
    };
    (l3.max(0.0), l2.max(0.0), v)
}

/// A cell's block (the cell grown by the window radius) must fit its plane with a mean squared
/// residual within this multiple of the predicted variance (or `flat_residual_factor` if lower)
/// for all the cell's pixels to be flat without a fit each. With the hundreds of points of a
/// block, noise alone stays below it by more than four standard deviations of the chi-square,
/// while a crease, a curved surface or a step anywhere in the block exceeds it (its residual
/// grows with the block's extent), and the block's pixels are then fitted one by one.
pub const CELL_RESIDUAL_FACTOR: f64 = 1.5;

/// Moment channels of one pixel: 1, x, y, z, the six products, sigma^2, jump flag.
type Channels = [f64; CH];

/// Reusable buffers of phase 1: pass the same one to [`local_fits_into`] frame after frame to
/// avoid allocating (and faulting in) the per-frame work buffers. Holds no state between calls
/// that affects the result.
#[derive(Clone, Debug, Default)]
pub struct LocalScratch {
    /// 1 where a valid pixel has a range jump to a 4-neighbour (or to no return).
    jump_any: Vec<u8>,
    /// Per row, the columns from its first to past its last pixel with a return (`(0, 0)` in
    /// a row without): the passes over every pixel skip the rest.
    row_span: Vec<(usize, usize)>,
    /// Geometric jump factor per column and per row: pitch x tan(max incidence).
    geo_col: Vec<f64>,
    geo_row: Vec<f64>,
    /// Column sums of the cell strips (previous strip's last rows, current strip, next strip's
    /// first rows) and the block column sums with their prefix over columns.
    strips: Strips,
    /// Buffers of the per-pixel box fits.
    fit: FitScratch,
}

/// Per-column moment sums of cell strips (one strip = the rows of one row of cells).
#[derive(Clone, Debug, Default)]
struct Strips {
    /// Whole current strip.
    cur_all: Vec<Channels>,
    /// Last `hy` rows of the previous strip.
    prev_tail: Vec<Channels>,
    /// Next strip: whole, first `hy` rows, last `hy` rows.
    next_all: Vec<Channels>,
    next_head: Vec<Channels>,
    next_tail: Vec<Channels>,
    /// Same for the current strip's first rows (kept when it was the next one).
    cur_tail: Vec<Channels>,
    /// Prefix over columns of the block column sums (w + 1 entries).
    prefix: Vec<Channels>,
}

/// Reusable buffers of [`PixelFits::fit_region`].
#[derive(Clone, Debug, Default)]
struct FitScratch {
    prefix: Vec<Channels>,
    ring: Vec<Channels>,
    sums: Vec<Channels>,
    batch: Batch,
}

/// One row's intermediate values of the window decisions, one array per quantity (see
/// [`PixelFits::decide_row`]).
#[derive(Clone, Debug, Default)]
struct Batch {
    /// [`Batch::LANES`] arrays of the row's length: `1 / count`; the covariance about the
    /// window's mean (xx, xy, xz, yy, yz, zz); the unit ray (x, y, z); the eigenvector
    /// estimate (x, y, z); the squared norms of the two inverse-iteration steps; the
    /// adjugate's trace; the smallest and middle eigenvalues. Entry t is of the row's t-th
    /// pixel with a fit (`fitted`).
    lanes: Vec<f64>,
    /// Columns (relative to the row's first) of the pixels with a return and enough points.
    fitted: Vec<u32>,
}

impl Batch {
    const LANES: usize = 18;
}

/// Clears `v` and fills it with `n` copies of `x` (keeps its allocation).
fn reset<T: Clone>(v: &mut Vec<T>, n: usize, x: T) {
    v.clear();
    v.resize(n, x);
}

/// The moments one point adds to a window (in the order [`MomentPlane::fit`] reads them): count,
/// the point `x` (relative to the window origin, m), its second moments (m²) and its range
/// variance `sigma_m`² (m²).
#[inline(always)]
fn point_moments(x: &Vector3<f64>, sigma_m: f64) -> [f64; 11] {
    [
        1.0,
        x.x,
        x.y,
        x.z,
        x.x * x.x,
        x.x * x.y,
        x.x * x.z,
        x.y * x.y,
        x.y * x.z,
        x.z * x.z,
        sigma_m * sigma_m,
    ]
}

/// What the per-pixel window fits need.
struct PixelFits<'a> {
    w: usize,
    h: usize,
    hx: usize,
    hy: usize,
    min_points: f64,
    floor2: f64,
    support1: f64,
    flat_factor: f64,
    cloud: &'a Cloud,
    jump_any: &'a [u8],
    /// [`LocalScratch::row_span`].
    row_span: &'a [(usize, usize)],
}

impl PixelFits<'_> {
    /// The channels of one valid pixel about `o`.
    #[inline(always)]
    fn channels(&self, q: usize, o: &Vector3<f64>) -> Channels {
        let mut c = [0.0; 12];
        c[..11].copy_from_slice(&point_moments(
            &(self.cloud.point(q) - o),
            self.cloud.sigma_m(q),
        ));
        c[11] = self.jump_any[q] as f64;
        c
    }

    /// Adds the channels (about `o`) of the valid pixels of image row `r` to `acc[column]`.
    #[inline]
    fn add_row(&self, r: usize, o: &Vector3<f64>, acc: &mut [Channels]) {
        let row = r * self.w;
        let valid = &self.cloud.valid[row..row + self.w];
        for (j, (a, &ok)) in acc.iter_mut().zip(valid).enumerate() {
            if ok {
                let v = self.channels(row + j, o);
                for c in 0..CH {
                    a[c] += v[c];
                }
            }
        }
    }

    /// Column sums of the strip of rows r0..r1: all of it, its first `hy` rows, its last `hy`
    /// rows (fewer if the strip is shorter).
    ///
    /// Column by column, each column's sum held in registers over the strip's rows (the rows
    /// are added in order, so the sums are those of adding the strip row by row).
    fn strip_sums(
        &self,
        r0: usize,
        r1: usize,
        o: &Vector3<f64>,
        all: &mut Vec<Channels>,
        head: &mut Vec<Channels>,
        tail: &mut Vec<Channels>,
    ) {
        let w = self.w;
        // Every entry is written below.
        all.resize(w, [0.0; CH]);
        head.resize(w, [0.0; CH]);
        tail.resize(w, [0.0; CH]);
        let len = r1 - r0;
        let th = self.hy.min(len);
        let valid = &self.cloud.valid;
        // Columns without a return in the strip sum to zero.
        let (a, b) = columns_with_returns(&self.row_span[r0..r1]);
        for v in [&mut all[..], &mut head[..], &mut tail[..]] {
            v[..a].fill([0.0; CH]);
            v[b..].fill([0.0; CH]);
        }
        for j in a..b {
            let mut acc = [0.0; CH];
            let mut h = [0.0; CH];
            let mut before_tail = [0.0; CH];
            for k in 0..len {
                let q = (r0 + k) * w + j;
                if valid[q] {
                    let v = self.channels(q, o);
                    for c in 0..CH {
                        acc[c] += v[c];
                    }
                }
                if k + 1 == th {
                    h = acc;
                }
                if k + th + 1 == len {
                    // Sum of the rows before the tail; the tail is the rest.
                    before_tail = acc;
                }
            }
            all[j] = acc;
            head[j] = h;
            tail[j] = if th == len {
                acc
            } else {
                let mut t = [0.0; CH];
                for c in 0..CH {
                    t[c] = acc[c] - before_tail[c];
                }
                t
            };
        }
    }

    /// Fast path of the cells of one row of cells (rows r0..r1) from the prefix over columns of
    /// its block column sums: a cell whose block (grown by the window radius) is all valid,
    /// holds no range jump and fits one plane within `factor` x the predicted variance has
    /// every pixel flat with the block's plane. Returns false (and writes nothing) otherwise.
    #[allow(clippy::too_many_arguments)]
    fn fit_cell(
        &self,
        prefix: &[Channels],
        r0: usize,
        r1: usize,
        c0: usize,
        c1: usize,
        factor: f64,
        out: &mut LocalFits,
    ) -> bool {
        let (w, cloud) = (self.w, self.cloud);
        let (br0, br1) = (r0.saturating_sub(self.hy), (r1 + self.hy).min(self.h));
        let (bc0, bc1) = (c0.saturating_sub(self.hx), (c1 + self.hx).min(w));
        let (a, b) = (&prefix[bc0], &prefix[bc1]);
        let mut m = [0.0f64; CH];
        for c in 0..CH {
            m[c] = b[c] - a[c];
        }
        let area = ((br1 - br0) * (bc1 - bc0)) as f64;
        // Counts are exact in f64: every pixel of the block valid, none next to a jump.
        if m[0] != area || m[11] != 0.0 {
            return false;
        }
        let cnt = m[0];
        let centre = (r0 + r1) / 2 * w + (c0 + c1) / 2;
        let ray = cloud.ray(centre);
        let Some(MomentPlane {
            l3,
            l2,
            normal: nrm,
            expected_m2: expected,
        }) = MomentPlane::fit(&m[..], &ray, self.floor2)
        else {
            return false;
        };
        // As for one window: the block's in-plane spread must determine its normal as well as
        // a full window's would.
        let support = self.support1 * ((2 * self.hx + 1) * (2 * self.hy + 1)) as f64 / cnt;
        if !(l2 > support * (2.0 * l3).max(expected) && l3 <= factor * expected) {
            return false;
        }
        let nvar = expected / (cnt * l2.max(1e-300));
        let s2 = m[10] / cnt;
        let nrm32 = nrm.cast::<f32>();
        // The incidence cosine of each pixel from the rows' ray bases (the rays themselves are
        // not read: at 640x480 they do not stay in cache).
        let cols = &cloud.column_sin_cos[c0..c1];
        for r in r0..r1 {
            let span = r * w + c0..r * w + c1;
            out.states[span.clone()].fill(STATE_FLAT);
            out.normals[span.clone()].fill(nrm32);
            out.residual_m2[span.clone()].fill(l3 as f32);
            out.normal_var_rad2[span.clone()].fill(nvar as f32);
            let [a, b, c] = &cloud.row_ray_basis[r];
            let (na, nb, nc) = (nrm.dot(a), nrm.dot(b), nrm.dot(c));
            for (e, &(sa, ca)) in out.expected_m2[span].iter_mut().zip(cols) {
                let c = sa * na + ca * nb + nc;
                *e = (s2 * c * c + self.floor2) as f32;
            }
        }
        true
    }

    /// [`PixelFits::fit_region`] about the point of the region's centre pixel (or `fallback`
    /// if that has no return).
    #[allow(clippy::too_many_arguments)]
    fn fit_run(
        &self,
        r0: usize,
        r1: usize,
        c0: usize,
        c1: usize,
        fallback: &Vector3<f64>,
        scratch: &mut FitScratch,
        out: &mut LocalFits,
    ) {
        let centre = (r0 + r1) / 2 * self.w + (c0 + c1) / 2;
        let o = if self.cloud.valid[centre] {
            self.cloud.point(centre)
        } else {
            *fallback
        };
        self.fit_region(r0, r1, c0, c1, &o, scratch, out);
    }

    /// Prefix over the columns `c0 - hx..c1 + hx` (clipped by the image) of image row i's
    /// channels about `o` (`prefix[0]` = 0).
    #[inline(always)]
    fn row_prefix(
        &self,
        i: usize,
        c0: usize,
        c1: usize,
        o: &Vector3<f64>,
        prefix: &mut Vec<Channels>,
    ) {
        let w = self.w;
        let s0 = c0.saturating_sub(self.hx);
        let s1 = (c1 + self.hx).min(w);
        // Every entry is written below (no capacity check per pixel).
        prefix.resize(s1 - s0 + 1, [0.0; CH]);
        prefix[0] = [0.0; CH];
        let mut acc = [0.0; CH];
        let valid = &self.cloud.valid[i * w + s0..i * w + s1];
        for (k, (&ok, dst)) in valid.iter().zip(prefix[1..].iter_mut()).enumerate() {
            if ok {
                let v = self.channels(i * w + s0 + k, o);
                for c in 0..CH {
                    acc[c] += v[c];
                }
            }
            *dst = acc;
        }
    }

    /// The prefix entries that bound the window of the region's column k: `(lo, hi)` with
    /// the window sum `prefix[hi] - prefix[lo]`.
    #[inline(always)]
    fn window_bounds(&self, c0: usize, k: usize) -> (usize, usize) {
        let s0 = c0.saturating_sub(self.hx);
        let j = c0 + k;
        (
            j.saturating_sub(self.hx) - s0,
            (j + self.hx + 1).min(self.w) - s0,
        )
    }

    /// Window sums of one image row for the columns c0..c1 (window clipped by the image).
    fn row_sums(
        &self,
        i: usize,
        c0: usize,
        c1: usize,
        o: &Vector3<f64>,
        prefix: &mut Vec<Channels>,
        dst: &mut [Channels],
    ) {
        self.row_prefix(i, c0, c1, o, prefix);
        for (k, d) in dst[..c1 - c0].iter_mut().enumerate() {
            let (lo, hi) = self.window_bounds(c0, k);
            let (a, b) = (&prefix[lo], &prefix[hi]);
            for c in 0..CH {
                d[c] = b[c] - a[c];
            }
        }
    }

    /// Per-pixel window fits of the pixels in rows r0..r1, columns c0..c1, from box sums of
    /// moments about `o`: a row prefix sum, then a ring of 2h+1 row sums kept incrementally.
    #[allow(clippy::too_many_arguments)]
    fn fit_region(
        &self,
        r0: usize,
        r1: usize,
        c0: usize,
        c1: usize,
        o: &Vector3<f64>,
        scratch: &mut FitScratch,
        out: &mut LocalFits,
    ) {
        let (w, h, hy) = (self.w, self.h, self.hy);
        let cw = c1 - c0;
        let ring_len = 2 * hy + 1;
        let FitScratch {
            prefix,
            ring,
            sums,
            batch,
        } = scratch;
        reset(ring, ring_len * cw, [0.0; CH]);
        reset(sums, cw, [0.0; CH]);
        let (mut lo, mut hi) = (r0.saturating_sub(hy), r0.saturating_sub(hy));
        for i in r0..r1 {
            let (want_lo, want_hi) = (i.saturating_sub(hy), (i + hy + 1).min(h));
            if want_lo == lo + 1 && want_hi == hi + 1 && hi - lo == ring_len {
                // The window slides by one row: the row leaving it and the row entering it share
                // a ring slot, updated in one pass (per entry the same operations, in the same
                // order, as subtracting the old row and then adding the new one).
                let a = lo % ring_len * cw;
                self.row_prefix(hi, c0, c1, o, prefix);
                let slots = ring[a..a + cw].iter_mut().zip(sums.iter_mut());
                for (k, (slot, s)) in slots.enumerate() {
                    let (l, u) = self.window_bounds(c0, k);
                    let (pa, pb) = (&prefix[l], &prefix[u]);
                    for c in 0..CH {
                        let new = pb[c] - pa[c];
                        s[c] = (s[c] - slot[c]) + new;
                        slot[c] = new;
                    }
                }
                lo += 1;
                hi += 1;
            }
            while lo < want_lo {
                let a = lo % ring_len * cw;
                for (s, v) in sums.iter_mut().zip(&ring[a..a + cw]) {
                    for c in 0..CH {
                        s[c] -= v[c];
                    }
                }
                lo += 1;
            }
            while hi < want_hi {
                let a = hi % ring_len * cw;
                let slot = &mut ring[a..a + cw];
                self.row_sums(hi, c0, c1, o, prefix, slot);
                for (s, v) in sums.iter_mut().zip(slot.iter()) {
                    for c in 0..CH {
                        s[c] += v[c];
                    }
                }
                hi += 1;
            }
            // Every pixel of the region is written: a valid one by its fit, any other with the
            // values of "no fit".
            out.plane_cell[i * w + c0..i * w + c1].fill(0);
            self.decide_row(i, c0, c1, sums, batch, out);
        }
    }

    /// [`PixelFits::decide`] for the pixels of row `i`, columns `c0..c1`, from their window
    /// sums, with the same arithmetic in the same order (bit for bit the same outputs), in
    /// stages over the row with one array per quantity: the middle stages are the same
    /// operations on every pixel, without branches, and run two pixels at a time in SIMD
    /// registers. Pixels without a return get the values of "no fit". The rays come from the
    /// row's basis (in f64: `cloud.rays` holds their f32 rounding, which would otherwise be
    /// read from memory).
    fn decide_row(
        &self,
        i: usize,
        c0: usize,
        c1: usize,
        sums: &[Channels],
        batch: &mut Batch,
        out: &mut LocalFits,
    ) {
        let (w, cw) = (self.w, c1 - c0);
        let sums = &sums[..cw];
        let valid = &self.cloud.valid[i * w + c0..i * w + c1];
        // The stages run over the pixels with a fit only (at silhouettes, many have no return).
        let Batch { lanes, fitted } = batch;
        fitted.clear();
        fitted.extend(
            (0..cw as u32)
                .filter(|&k| valid[k as usize] & (sums[k as usize][0] >= self.min_points)),
        );
        let nf = fitted.len();
        // At least one entry per array (chunks of length 0 are refused).
        let nl = nf.max(1);
        // Every entry is written (stage 1, 2, 3) before it is read (stages 2, 3, 4).
        lanes.resize(Batch::LANES * nl, 0.0);
        let mut lanes = lanes.chunks_exact_mut(nl);
        let mut lane = || lanes.next().unwrap_or_default();
        let (inv, a00, a01, a02, a11, a12, a22) =
            (lane(), lane(), lane(), lane(), lane(), lane(), lane());
        let (rx, ry, rz, vx, vy, vz) = (lane(), lane(), lane(), lane(), lane(), lane());
        let (m1, m2, tj, l3, l2) = (lane(), lane(), lane(), lane(), lane());
        // 1. Covariances about the mean, and rays (as in `decide`).
        let [ba, bb, bc] = &self.cloud.row_ray_basis[i];
        let cols = &self.cloud.column_sin_cos[c0..c1];
        for (k, &col) in fitted[..nf].iter().enumerate() {
            let s = &sums[col as usize];
            let iv = 1.0 / s[0];
            let (mx, my, mz) = (s[1] * iv, s[2] * iv, s[3] * iv);
            inv[k] = iv;
            a00[k] = s[4] * iv - mx * mx;
            a01[k] = s[5] * iv - mx * my;
            a02[k] = s[6] * iv - mx * mz;
            a11[k] = s[7] * iv - my * my;
            a12[k] = s[8] * iv - my * mz;
            a22[k] = s[9] * iv - mz * mz;
            let (sa, ca) = cols[col as usize];
            rx[k] = sa * ba.x + ca * bb.x + bc.x;
            ry[k] = sa * ba.y + ca * bb.y + bc.y;
            rz[k] = sa * ba.z + ca * bb.z + bc.z;
        }
        // 2. Two inverse-iteration steps with the adjugate (as in `smallest_eigen_fast`).
        for k in 0..nf {
            let [j00, j01, j02, j11, j12, j22] =
                adjugate(a00[k], a01[k], a02[k], a11[k], a12[k], a22[k]);
            let (x, y, z) = (rx[k], ry[k], rz[k]);
            let (x1, y1, z1) = (
                j00 * x + j01 * y + j02 * z,
                j01 * x + j11 * y + j12 * z,
                j02 * x + j12 * y + j22 * z,
            );
            m1[k] = x1 * x1 + y1 * y1 + z1 * z1;
            let (x2, y2, z2) = (
                j00 * x1 + j01 * y1 + j02 * z1,
                j01 * x1 + j11 * y1 + j12 * z1,
                j02 * x1 + j12 * y1 + j22 * z1,
            );
            m2[k] = x2 * x2 + y2 * y2 + z2 * z2;
            (vx[k], vy[k], vz[k]) = (x2, y2, z2);
            tj[k] = j00 + j11 + j22;
        }
        // 3. The unit eigenvector, its Rayleigh quotient and the middle eigenvalue.
        for k in 0..nf {
            let (a00, a01, a02, a11, a12, a22) = (a00[k], a01[k], a02[k], a11[k], a12[k], a22[k]);
            let f = 1.0 / m2[k].sqrt();
            let (x, y, z) = (vx[k] * f, vy[k] * f, vz[k] * f);
            let e3 = (a00 * x * x
                + a11 * y * y
                + a22 * z * z
                + 2.0 * (a01 * x * y + a02 * x * z + a12 * y * z))
                .max(0.0);
            let tr = a00 + a11 + a22;
            let s = (tr - e3).max(0.0);
            let prod = (tj[k] - e3 * s).max(0.0);
            let disc = (s * s - 4.0 * prod).max(0.0);
            (vx[k], vy[k], vz[k]) = (x, y, z);
            l3[k] = e3;
            l2[k] = 0.5 * (s - disc.sqrt());
        }
        // 4. States and outputs (as in `decide`); `t` is the next pixel with a fit.
        let mut t = 0;
        for k in 0..cw {
            let p = i * w + c0 + k;
            let s = &sums[k];
            if !valid[k] {
                out.states[p] = STATE_INVALID;
                no_plane(out, p, self.floor2);
                continue;
            }
            if s[0] < self.min_points {
                out.states[p] = STATE_STEP;
                no_plane(out, p, self.floor2);
                continue;
            }
            debug_assert_eq!(fitted[t] as usize, k);
            let k = t;
            t += 1;
            let (n1, n2) = (m1[k], m2[k]);
            if n1.is_nan() || n1 <= 0.0 || n2.is_nan() || n2 <= 0.0 || !n2.is_finite() {
                // No plane (`smallest_eigen_fast` gives `None`).
                out.states[p] = if s[11] > 0.5 { STATE_STEP } else { STATE_ROOF };
                no_plane(out, p, self.floor2);
                continue;
            }
            let ray = Vector3::new(rx[k], ry[k], rz[k]);
            let nrm = Vector3::new(vx[k], vy[k], vz[k]);
            self.write_fit(p, s, inv[k], &ray, nrm, l3[k], l2[k], out);
        }
    }

    /// The outputs and state of pixel `p` whose window (sums `s`, `inv` = 1 / count) has the
    /// smallest eigenvalue `l3` with unit eigenvector `nrm` and the middle eigenvalue `l2`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn write_fit(
        &self,
        p: usize,
        s: &Channels,
        inv: f64,
        ray: &Vector3<f64>,
        mut nrm: Vector3<f64>,
        l3: f64,
        l2: f64,
        out: &mut LocalFits,
    ) {
        if nrm.dot(ray) > 0.0 {
            nrm = -nrm;
        }
        let cosi = nrm.dot(ray).abs();
        let expected = s[10] * inv * cosi * cosi + self.floor2;
        out.normals[p] = nrm.cast();
        out.residual_m2[p] = l3 as f32;
        out.expected_m2[p] = expected as f32;
        out.normal_var_rad2[p] = (expected / (s[0] * l2.max(1e-300))) as f32;
        // A window whose points are (nearly) collinear has no plane: its in-plane spread
        // must exceed the noise, as much as a full `window_radius_px` window's would (an
        // enlarged window of N points determines its normal as well with N0/N of that).
        let planar_support = l2 > self.support1 * (2.0 * l3).max(expected);
        out.states[p] = if planar_support && l3 <= self.flat_factor * expected {
            STATE_FLAT
        } else if s[11] > 0.5 {
            STATE_STEP
        } else {
            STATE_ROOF
        };
    }

    /// The reference of [`PixelFits::decide_row`], one pixel at a time.
    ///
    /// The state of valid pixel `p` of unit ray `ray` from its window sums `s` (every output of
    /// `p` but `plane_cell` is written).
    #[cfg(test)]
    fn decide(&self, p: usize, s: &Channels, ray: &Vector3<f64>, out: &mut LocalFits) {
        let cnt = s[0];
        if cnt < self.min_points {
            out.states[p] = STATE_STEP;
            no_plane(out, p, self.floor2);
            return;
        }
        let inv = 1.0 / cnt;
        let m = Vector3::new(s[1] * inv, s[2] * inv, s[3] * inv);
        let cxx = s[4] * inv - m.x * m.x;
        let cxy = s[5] * inv - m.x * m.y;
        let cxz = s[6] * inv - m.x * m.z;
        let cyy = s[7] * inv - m.y * m.y;
        let cyz = s[8] * inv - m.y * m.z;
        let czz = s[9] * inv - m.z * m.z;
        let Some((l3, l2, nrm)) = smallest_eigen_fast(cxx, cxy, cxz, cyy, cyz, czz, ray) else {
            out.states[p] = if s[11] > 0.5 { STATE_STEP } else { STATE_ROOF };
            no_plane(out, p, self.floor2);
            return;
        };
        self.write_fit(p, s, inv, ray, nrm, l3, l2, out);
    }
}

/// Phase 1: local plane fits and the state image.
///
/// Allocates its result and work buffers; [`local_fits_into`] reuses them across frames.
pub fn local_fits(frame: &RangeFrame, cloud: &Cloud, params: &SegmentationParams) -> LocalFits {
    let mut out = LocalFits::default();
    local_fits_into(frame, cloud, params, &mut LocalScratch::default(), &mut out);
    out
}

/// [`local_fits`] into `out` with the work buffers of `scratch`, both reused across calls
/// (the result is the same as [`local_fits`]'s). The cells without any return that had none
/// in the previous call on `out` either are not written again: they still hold its values of
/// "no fit" (`LocalFits` gives its images read-only).
///
/// # Performance
/// O(1) per pixel: jumps in one pass; the cells' block moments from column sums of each row of
/// cells (every pixel summed once) and a prefix over columns; box sums only in cells that fail.
/// The passes skip the columns before a row's first and after its last return, and cells
/// without return stay untouched from frame to frame (most of a hemispheric raster around a
/// small target).
pub fn local_fits_into(
    frame: &RangeFrame,
    cloud: &Cloud,
    params: &SegmentationParams,
    scratch: &mut LocalScratch,
    out: &mut LocalFits,
) {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    let window = Window::of(frame, params);
    let (hx, hr) = (window.hx, window.hy);
    let h0 = params.window_radius_px as f64;
    let support1 = (2.0 * h0 + 1.0).powi(2) / ((2 * hx + 1) * (2 * hr + 1)) as f64;
    let floor2 = params.residual_floor_m * params.residual_floor_m;

    out.window = window;
    // Outputs of a previous frame of the same size are overwritten in place, each pixel once:
    // a fast-path cell with its plane, any other cell with the values of "no fit" and then
    // its fits. Otherwise the per-pixel outputs grow band by band (a row of cells at a time)
    // with those values, so that each is first written while the band's fits are hot in cache;
    // growing by bands must not reallocate (a fresh `LocalFits` would otherwise copy and fault
    // in its buffers about twice).
    let in_place = [
        out.states.len(),
        out.normals.len(),
        out.residual_m2.len(),
        out.expected_m2.len(),
        out.normal_var_rad2.len(),
        out.plane_cell.len(),
    ]
    .iter()
    .all(|&len| len == n);
    if !in_place {
        out.states.clear();
        out.normals.clear();
        out.residual_m2.clear();
        out.expected_m2.clear();
        out.normal_var_rad2.clear();
        out.plane_cell.clear();
        out.states.reserve(n);
        out.normals.reserve(n);
        out.residual_m2.reserve(n);
        out.expected_m2.reserve(n);
        out.normal_var_rad2.reserve(n);
        out.plane_cell.reserve(n);
    }

    let LocalScratch {
        row_span,
        jump_any,
        geo_col,
        geo_row,
        strips,
        fit,
    } = scratch;
    row_spans(&cloud.valid, w, row_span);
    jumps(
        frame, cloud, params, row_span, geo_col, geo_row, jump_any, out,
    );

    // Reference point for numerical conditioning of the moments (of the cells and of the
    // second scale; each region of per-pixel fits uses a point of its own).
    let origin = cloud.origin;
    let pf = PixelFits {
        w,
        h,
        hx,
        hy: hr,
        min_points: window.min_points as f64,
        floor2,
        support1,
        flat_factor: params.flat_residual_factor,
        cloud,
        jump_any,
        row_span,
    };
    let cell = params.cell_size_px as usize;
    let second = SecondScale::new(params, &window);
    if cell == 0 {
        out.blank = BlankCells::default();
        if in_place {
            no_fit(out, 0, h, 0, w, w, floor2);
        } else {
            grow_outputs(out, n, floor2);
        }
        pf.fit_region(0, h, 0, w, &origin, fit, out);
        if let Some(s) = &second {
            s.refit(&pf, 0, h, &origin, out);
        }
    } else {
        fit_cells(
            &pf,
            cell,
            params,
            &origin,
            second.as_ref(),
            in_place,
            strips,
            fit,
            out,
        );
    }
}

/// Per row of the validity image `valid` (`w` wide), the columns from its first to past its
/// last valid pixel, `(0, 0)` in a row without ([`LocalScratch::row_span`]).
fn row_spans(valid: &[bool], w: usize, spans: &mut Vec<(usize, usize)>) {
    spans.clear();
    if w == 0 {
        return;
    }
    spans.extend(valid.chunks_exact(w).map(|v| {
        match (v.iter().position(|&x| x), v.iter().rposition(|&x| x)) {
            (Some(a), Some(b)) => (a, b + 1),
            _ => (0, 0),
        }
    }));
}

/// The columns from the first to past the last return of the rows whose [`row_spans`] are
/// `spans` (`(0, 0)` when none has a return).
fn columns_with_returns(spans: &[(usize, usize)]) -> (usize, usize) {
    spans
        .iter()
        .filter(|s| s.0 < s.1)
        .fold(None, |acc: Option<(usize, usize)>, s| {
            Some(acc.map_or(*s, |(a, b)| (a.min(s.0), b.max(s.1))))
        })
        .unwrap_or((0, 0))
}

/// Writes the plane outputs of pixel `p` without a fit (as [`grow_outputs`]; not its state or
/// `plane_cell`).
#[inline(always)]
fn no_plane(out: &mut LocalFits, p: usize, floor2: f64) {
    out.normals[p] = Vector3::zeros();
    out.residual_m2[p] = f32::INFINITY;
    out.expected_m2[p] = floor2 as f32;
    out.normal_var_rad2[p] = f32::INFINITY;
}

/// Writes the values of a pixel without a fit (as [`grow_outputs`]) to rows r0..r1, columns
/// c0..c1 of images `w` pixels wide.
fn no_fit(out: &mut LocalFits, r0: usize, r1: usize, c0: usize, c1: usize, w: usize, floor2: f64) {
    for r in r0..r1 {
        let span = r * w + c0..r * w + c1;
        out.states[span.clone()].fill(STATE_INVALID);
        out.normals[span.clone()].fill(Vector3::zeros());
        out.residual_m2[span.clone()].fill(f32::INFINITY);
        out.expected_m2[span.clone()].fill(floor2 as f32);
        out.normal_var_rad2[span.clone()].fill(f32::INFINITY);
        out.plane_cell[span].fill(0);
    }
}

/// Extends the per-pixel outputs to `len` pixels with the values of a pixel without a fit.
fn grow_outputs(out: &mut LocalFits, len: usize, floor2: f64) {
    out.states.resize(len, STATE_INVALID);
    out.normals.resize(len, Vector3::zeros());
    out.residual_m2.resize(len, f32::INFINITY);
    out.expected_m2.resize(len, floor2 as f32);
    out.normal_var_rad2.resize(len, f32::INFINITY);
    out.plane_cell.resize(len, 0);
}

/// Range jumps between 4-neighbours: `out.jump_right`, `out.jump_down` and, per valid pixel,
/// `jump_any` (a jump to or from any 4-neighbour, or a neighbour without return).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn jumps(
    frame: &RangeFrame,
    cloud: &Cloud,
    params: &SegmentationParams,
    row_span: &[(usize, usize)],
    geo_col: &mut Vec<f64>,
    geo_row: &mut Vec<f64>,
    jump_any: &mut Vec<u8>,
    out: &mut LocalFits,
) {
    let (w, h) = (frame.width, frame.height);
    let tan_max = params.max_incidence_angle_rad.tan();
    geo_col.clear();
    geo_col.extend((0..w).map(|j| frame.pixel_pitch_rad(0, j).0 * tan_max));
    geo_row.clear();
    geo_row.extend((0..h).map(|i| frame.pixel_pitch_rad(i, 0).1 * tan_max));
    // Every entry of the three images is written below (the last column's jump to the right
    // and the last row's jump down are false).
    jump_any.resize(w * h, 0);
    out.jump_right.resize(w * h, false);
    out.jump_down.resize(w * h, false);
    let k2 = params.step_jump_sigma_factor * params.step_jump_sigma_factor;
    let t_min = params.step_min_jump_m;
    // |r - rq| > jump_threshold(min(r, rq), s, sq, pitch, 1), without the square root: the
    // threshold is the larger of the geometric bound and the noise bound. Where either pixel
    // has no return the comparison is false (NaN) or meaningless and validity decides (with
    // `&` and `|`, not `&&` and `||`: every term is evaluated, the loops have no branches).
    // The minimum and maxima are plain comparisons (`f64::min`/`max` also order NaNs, which
    // costs instructions): equal for the finite values of valid pixels.
    let jumps = |r: f32, rq: f32, s: f32, sq: f32, geo: f64| {
        let (r, rq, s, sq) = (r as f64, rq as f64, s as f64, sq as f64);
        let lo = if rq < r { rq } else { r };
        let g = lo * geo;
        let t = if g > t_min { g } else { t_min };
        let d = r - rq;
        let (tt, noise) = (t * t, k2 * (s * s + sq * sq));
        d * d > (if noise > tt { noise } else { tt })
    };
    let (valid, sig, range) = (&cloud.valid, &cloud.sigma, &frame.range_m);
    for i in 0..h {
        // All three images are false (0) at a pixel without return: only the row's span of
        // valid pixels is computed, the rest filled.
        let (a, b) = row_span[i];
        let row = i * w..(i + 1) * w;
        let (v, s, r) = (&valid[row.clone()], &sig[row.clone()], &range[row.clone()]);
        let right = &mut out.jump_right[row.clone()];
        right[..a].fill(false);
        let rb = b.min(w - 1);
        for j in a..rb {
            let (vj, vk) = (v[j], v[j + 1]);
            right[j] = vj & (!vk | jumps(r[j], r[j + 1], s[j], s[j + 1], geo_col[j]));
        }
        right[rb.max(a)..].fill(false);
        let down = &mut out.jump_down[row.clone()];
        down[..a].fill(false);
        down[b..].fill(false);
        if i + 1 < h {
            let below = i * w + w..i * w + 2 * w;
            let (vb, sb, rb) = (&valid[below.clone()], &sig[below.clone()], &range[below]);
            let gy = geo_row[i];
            for j in a..b {
                down[j] = v[j] & (!vb[j] | jumps(r[j], rb[j], s[j], sb[j], gy));
            }
        } else {
            down[a..b].fill(false);
        }
        // A valid pixel is next to a jump when it has one to its right or lower neighbour, its
        // left or upper neighbour has one to it, or that neighbour has no return.
        let (right, down) = (&out.jump_right[row.clone()], &out.jump_down[row.clone()]);
        let any = &mut jump_any[row.clone()];
        any[..a].fill(0);
        any[b..].fill(0);
        let mut from = a;
        if a == 0 && b > 0 {
            any[0] = (v[0] & (right[0] | down[0])) as u8;
            from = 1;
        }
        for j in from..b {
            any[j] = (v[j] & (right[j] | down[j] | right[j - 1] | !v[j - 1])) as u8;
        }
        if i > 0 {
            let above = i * w - w..i * w;
            let (va, da) = (&valid[above.clone()], &out.jump_down[above]);
            for j in a..b {
                any[j] |= (v[j] & (da[j] | !va[j])) as u8;
            }
        }
    }
}

/// Seed key of pixel `a` for the plane split of [`crate::grow`], from its local residual and
/// predicted variance: the normalised residual `residual / expected` rounded to f32 (whose bits
/// order like the non-negative values) above the pixel index, so that the keys order seeds by
/// increasing residual, ties by index.
#[inline]
pub(crate) fn seed_key(residual_m2: f32, expected_m2: f32, a: u32) -> u64 {
    let r = f64::from(residual_m2) / f64::from(expected_m2);
    let bits = if r.is_finite() && r > 0.0 {
        (r as f32).to_bits()
    } else if r.is_finite() {
        0
    } else {
        u32::MAX
    };
    (u64::from(bits) << 32) | u64::from(a)
}

/// The lowest [`seed_key`] of the pixels of the rectangle `(r0, r1, c0, c1)` (rows r0..r1,
/// columns c0..c1) of images `w` pixels wide, by brute force.
pub(crate) fn lowest_seed_key_scan(
    residual_m2: &[f32],
    expected_m2: &[f32],
    w: usize,
    (r0, r1, c0, c1): (usize, usize, usize, usize),
) -> u64 {
    let mut lowest = u64::MAX;
    for r in r0..r1 {
        for a in r * w + c0..r * w + c1 {
            lowest = lowest.min(seed_key(residual_m2[a], expected_m2[a], a as u32));
        }
    }
    lowest
}

/// [`lowest_seed_key_scan`] without a division per pixel. A fast-path cell's pixels share one
/// residual `l3` (the block's), so the key `f32(l3 / e)` is lowest where the predicted variance
/// `e` is highest: one pass takes the maximum `e*` (and checks that the residuals are equal),
/// a second computes keys only for the pixels with `e >= e* (1 - 1e-6)`. Any other pixel's
/// ratio exceeds `r* = l3 / e*` by a factor above `1 + 1e-6`, more than the 1.8e-7 by which two
/// values rounding to one f32 can differ (half an ulp each side, also across a binade), so its
/// key is higher. Rectangles that do not qualify (unequal residuals, `r*` outside f32's normal
/// range) are scanned.
pub(crate) fn lowest_seed_key(
    residual_m2: &[f32],
    expected_m2: &[f32],
    w: usize,
    rect: (usize, usize, usize, usize),
) -> u64 {
    let (res, exp) = (residual_m2, expected_m2);
    let (r0, r1, c0, c1) = rect;
    if r0 >= r1 || c0 >= c1 {
        return u64::MAX;
    }
    let l3 = res[r0 * w + c0];
    let mut e_max = f32::NEG_INFINITY;
    let mut same = true;
    for r in r0..r1 {
        let span = r * w + c0..r * w + c1;
        for (&e, &l) in exp[span.clone()].iter().zip(&res[span]) {
            e_max = if e > e_max { e } else { e_max };
            same &= l.to_bits() == l3.to_bits();
        }
    }
    // The keys' ratios are formed in f64 from the stored (f32) values, as in `seed_key`.
    let (l3, e_max) = (f64::from(l3), f64::from(e_max));
    let r_star = l3 / e_max;
    if !same || !(1e-30..=1e30).contains(&r_star) {
        return lowest_seed_key_scan(res, exp, w, rect);
    }
    let e_lo = e_max * (1.0 - 1e-6);
    let mut lowest = u64::MAX;
    for r in r0..r1 {
        for (a, &e) in (r * w + c0..).zip(&exp[r * w + c0..r * w + c1]) {
            if f64::from(e) >= e_lo {
                lowest = lowest.min(seed_key(res[a], e, a as u32));
            }
        }
    }
    lowest
}

/// The cell fast path and, in the cells that fail it, per-pixel fits (runs of such cells in a
/// row of cells share one pass), then the second scale, one row of cells at a time.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn fit_cells(
    pf: &PixelFits<'_>,
    cell: usize,
    params: &SegmentationParams,
    origin: &Vector3<f64>,
    second: Option<&SecondScale>,
    in_place: bool,
    strips: &mut Strips,
    fit: &mut FitScratch,
    out: &mut LocalFits,
) {
    let (w, h, hy) = (pf.w, pf.h, pf.hy);
    let cloud = pf.cloud;
    let cell_factor = params.flat_residual_factor.min(CELL_RESIDUAL_FACTOR);
    let Strips {
        cur_all,
        prev_tail,
        next_all,
        next_head,
        next_tail,
        cur_tail,
        prefix,
    } = strips;
    // With hy <= cell a block spans at most the neighbouring strips; otherwise its column
    // sums are summed row by row.
    let by_strips = hy <= cell;
    if by_strips {
        reset(prev_tail, w, [0.0; CH]);
        pf.strip_sums(0, cell.min(h), origin, next_all, next_head, next_tail);
    }
    // The cells still holding "no fit" from the previous call on these buffers (none unless
    // it wrote them in place with the same sizes and floor); new outputs are all "no fit".
    let ncw = w.div_ceil(cell);
    let mut blank = std::mem::take(&mut out.blank);
    let key = (w, h, cell, pf.floor2.to_bits());
    if !in_place || blank.key != key {
        blank.key = key;
        blank.cells.clear();
    }
    blank.cells.resize(ncw * h.div_ceil(cell), false);
    out.cell_seed
        .resize(ncw * h.div_ceil(cell) + 1, CellSeed::default());
    let mut block = Vec::new();
    for r0 in (0..h).step_by(cell) {
        let r1 = (r0 + cell).min(h);
        if !in_place {
            grow_outputs(out, r1 * w, pf.floor2);
        }
        // The columns a..b hold the returns of the blocks' rows; the block column sums are zero
        // elsewhere: the prefix is zero up to a, written from there to b below, constant after.
        let (a, b) = columns_with_returns(&pf.row_span[r0.saturating_sub(hy)..(r1 + hy).min(h)]);
        prefix.resize(w + 1, [0.0; CH]);
        prefix[..=a].fill([0.0; CH]);
        if by_strips {
            std::mem::swap(cur_all, next_all);
            std::mem::swap(cur_tail, next_tail);
            if r1 < h {
                pf.strip_sums(
                    r1,
                    (r1 + cell).min(h),
                    origin,
                    next_all,
                    next_head,
                    next_tail,
                );
            } else {
                reset(next_head, w, [0.0; CH]);
            }
            for j in a..b {
                let (a, b, c, d) = (&prev_tail[j], &cur_all[j], &next_head[j], &prefix[j]);
                let mut s = [0.0; CH];
                for k in 0..CH {
                    s[k] = d[k] + (a[k] + b[k] + c[k]);
                }
                prefix[j + 1] = s;
            }
            std::mem::swap(prev_tail, cur_tail);
        } else {
            reset(&mut block, w, [0.0; CH]);
            for r in r0.saturating_sub(hy)..(r1 + hy).min(h) {
                pf.add_row(r, origin, &mut block);
            }
            for j in a..b {
                let mut s = prefix[j];
                for k in 0..CH {
                    s[k] += block[j][k];
                }
                prefix[j + 1] = s;
            }
        }
        // Past the span the block column sums are zero: the prefix stays at its last value.
        let last = prefix[b];
        prefix[b + 1..].fill(last);
        // Consecutive cells of this row that need per-pixel fits are fitted as one region
        // (the window's margin is then paid once per run, not once per cell).
        let mut run_start: Option<usize> = None;
        let mut c0 = 0;
        while c0 < w {
            let c1 = (c0 + cell).min(w);
            let flat = pf.fit_cell(prefix, r0, r1, c0, c1, cell_factor, out);
            if flat {
                let id = (r0 / cell * w.div_ceil(cell) + c0 / cell + 1) as u32;
                for r in r0..r1 {
                    out.plane_cell[r * w + c0..r * w + c1].fill(id);
                }
                out.cell_seed[id as usize] = CellSeed {
                    key: lowest_seed_key(&out.residual_m2, &out.expected_m2, w, (r0, r1, c0, c1)),
                    pixels: ((r1 - r0) * (c1 - c0)) as u32,
                };
            }
            let done = flat
                || !(r0..r1).any(|r| {
                    let (a, b) = pf.row_span[r];
                    a < c1 && c0 < b && cloud.valid[r * w + c0..r * w + c1].contains(&true)
                });
            let k = r0 / cell * ncw + c0 / cell;
            let empty = done && !flat;
            if empty && in_place && !blank.cells[k] {
                // No pixel with a return: no fit (the cells of a run are written by its fits).
                no_fit(out, r0, r1, c0, c1, w, pf.floor2);
            }
            blank.cells[k] = empty;
            match (done, run_start) {
                (false, None) => run_start = Some(c0),
                (true, Some(a)) => {
                    pf.fit_run(r0, r1, a, c0, origin, fit, out);
                    run_start = None;
                }
                _ => {}
            }
            c0 = c1;
        }
        if let Some(a) = run_start {
            pf.fit_run(r0, r1, a, w, origin, fit, out);
        }
        if let Some(s) = second {
            #[cfg(test)]
            match tests::REFIT.with(std::cell::Cell::get) {
                tests::Refit::Cached => {}
                tests::Refit::Direct => {
                    s.refit_direct(pf, r0..r1, origin, out);
                    continue;
                }
                tests::Refit::None => continue,
            }
            s.refit(pf, r0, r1, origin, out);
        }
    }
    out.blank = blank;
}

/// Second scale: a step pixel's (2h+1)^2 window straddles a range jump, but the pixel itself
/// may lie on a surface (next to an occluding edge, or on a thin strut a few pixels across).
/// Roof pixels may be on a strongly curved surface (a strut a few pixels across). Refit those
/// pixels with a window of half the radius (3x3 with the 5x5 window); they are flat if that
/// window holds no range jump and fits a plane within noise: step pixels with the usual factor,
/// roof pixels only with a mean squared residual no larger than the predicted variance (at
/// pixel scale a crease can look nearly flat, and must stay a roof).
struct SecondScale {
    sx: usize,
    sy: usize,
    min_pts: usize,
    support2: f64,
    step_factor: f64,
    roof_factor: f64,
}

impl SecondScale {
    /// None when the window is too small to halve.
    fn new(params: &SegmentationParams, window: &Window) -> Option<Self> {
        let (hx, hr) = (window.hx, window.hy);
        if hx.min(hr) <= 1 {
            return None;
        }
        let (sx, sy) = (hx.div_ceil(2).min(hx - 1), hr.div_ceil(2).min(hr - 1));
        let area2 = (2 * sx + 1) * (2 * sy + 1);
        Some(SecondScale {
            sx,
            sy,
            min_pts: window.min_points.min((2 * area2).div_ceil(3)),
            support2: 9.0 / area2 as f64,
            step_factor: params.flat_residual_factor,
            roof_factor: params.flat_residual_factor.min(1.0),
        })
    }

    /// Refits the step and roof pixels of rows r0..r1 (their first-scale states final).
    #[inline(never)]
    fn refit(
        &self,
        pf: &PixelFits<'_>,
        r0: usize,
        r1: usize,
        origin: &Vector3<f64>,
        out: &mut LocalFits,
    ) {
        let (w, h, cloud) = (pf.w, pf.h, pf.cloud);
        let sx = self.sx;
        let sig = &cloud.sigma;
        // Step and roof codes have bit 1 set, flat and invalid ones do not: eight pixels
        // without a step or roof are passed over with one test.
        const _: () = assert!(
            STATE_STEP & 2 != 0
                && STATE_ROOF & 2 != 0
                && STATE_FLAT & 2 == 0
                && STATE_INVALID & 2 == 0
        );
        // The moment sums of the windows' columns: the windows of two neighbouring pixels of a
        // row share all but one column, so each column's sum over the window's rows is computed
        // once per row of windows. Slot `col % ring_len` holds column `col`'s sum for the
        // windows of image row `i` when its tag is `i * w + col`.
        let ring_len = 2 * sx + 1;
        let mut ring: Vec<[f64; 11]> = Vec::new();
        let mut tags: Vec<usize> = Vec::new();
        let mut jump_flags: Vec<(bool, bool)> = Vec::new();
        let mut jump_tags: Vec<usize> = Vec::new();
        let end = r1 * w;
        let mut next = r0 * w;
        while next < end {
            if next + 8 <= end {
                let mut b = [0u8; 8];
                b.copy_from_slice(&out.states[next..next + 8]);
                if u64::from_ne_bytes(b) & 0x0202_0202_0202_0202 == 0 {
                    next += 8;
                    continue;
                }
            }
            let p = next;
            next += 1;
            let Some(factor) = self.factor(out.states[p]) else {
                continue;
            };
            let (i, [ra, rb, ca, cb]) = (p / w, self.window(p, w, h));
            // No range jump between two of the window's pixels (a jump to the right of the
            // last column or below the last row is outside the window; jumps are only ever
            // flagged at valid pixels). Checked on the flags before any moment is summed:
            // most step pixels have one. Per column, cached like the moment sums: a jump to
            // the right neighbour in one of the window's rows, a jump to the pixel below in one
            // of its rows but the last.
            if ring.is_empty() {
                ring.resize(ring_len, [0.0; 11]);
                tags.resize(ring_len, usize::MAX);
                jump_flags.resize(ring_len, (false, false));
                jump_tags.resize(ring_len, usize::MAX);
            }
            let mut jump = false;
            let mut slot = ca % ring_len;
            for col in ca..cb {
                if jump_tags[slot] != i * w + col {
                    jump_tags[slot] = i * w + col;
                    jump_flags[slot] = (
                        (ra..rb).any(|r| out.jump_right[r * w + col]),
                        (ra..rb - 1).any(|r| out.jump_down[r * w + col]),
                    );
                }
                let (right, down) = jump_flags[slot];
                if (right && col + 1 < cb) || down {
                    jump = true;
                    break;
                }
                slot = if slot + 1 == ring_len { 0 } else { slot + 1 };
            }
            if jump {
                continue;
            }
            // Moments of the window's valid pixels: its column sums (the columns not summed yet
            // first), added in column order.
            let mut m = [0.0f64; 11];
            let mut slot = ca % ring_len;
            for col in ca..cb {
                if tags[slot] != i * w + col {
                    tags[slot] = i * w + col;
                    let mut sum = [0.0f64; 11];
                    for r in ra..rb {
                        let q = r * w + col;
                        if cloud.valid[q] {
                            let v = point_moments(
                                &(cloud.points[q].cast() - origin),
                                f64::from(sig[q]),
                            );
                            for c in 0..11 {
                                sum[c] += v[c];
                            }
                        }
                    }
                    ring[slot] = sum;
                }
                let v = &ring[slot];
                for c in 0..11 {
                    m[c] += v[c];
                }
                slot = if slot + 1 == ring_len { 0 } else { slot + 1 };
            }
            self.accept(pf, p, factor, &m, out);
        }
    }

    /// The residual factor of a pixel of state `state` if it is refitted (step and roof).
    #[inline]
    fn factor(&self, state: u8) -> Option<f64> {
        match state {
            STATE_STEP => Some(self.step_factor),
            STATE_ROOF => Some(self.roof_factor),
            _ => None,
        }
    }

    /// The rows `ra..rb` and columns `ca..cb` of pixel `p`'s window (clipped by the image).
    #[inline]
    fn window(&self, p: usize, w: usize, h: usize) -> [usize; 4] {
        let (i, j) = (p / w, p % w);
        [
            i.saturating_sub(self.sy),
            (i + self.sy + 1).min(h),
            j.saturating_sub(self.sx),
            (j + self.sx + 1).min(w),
        ]
    }

    /// Pixel `p` (a step or roof pixel; `factor` its residual factor) becomes flat with the
    /// plane of its window's moments `m` if that plane fits and is supported.
    #[inline]
    fn accept(
        &self,
        pf: &PixelFits<'_>,
        p: usize,
        factor: f64,
        m: &[f64; 11],
        out: &mut LocalFits,
    ) {
        if (m[0] as usize) < self.min_pts {
            return;
        }
        // The stored ray, recomputed (the ray image is out of cache at 640x480).
        let ray = pf.cloud.ray_at(p / pf.w, p % pf.w);
        let Some(MomentPlane {
            l3,
            l2,
            normal: nrm,
            expected_m2: expected,
        }) = MomentPlane::fit(&m[..], &ray, pf.floor2)
        else {
            return;
        };
        if l2 > self.support2 * (2.0 * l3).max(expected) && l3 <= factor * expected {
            out.states[p] = STATE_FLAT;
            out.normals[p] = nrm.cast();
            out.residual_m2[p] = l3 as f32;
            out.expected_m2[p] = expected as f32;
            out.normal_var_rad2[p] = (expected / (m[0] * l2)) as f32;
        }
    }
}

#[cfg(test)]
impl SecondScale {
    /// [`SecondScale::refit`] by brute force: each window's jump flags and moments read pixel
    /// by pixel (the reference of the per-column caches).
    fn refit_direct(
        &self,
        pf: &PixelFits<'_>,
        rows: std::ops::Range<usize>,
        origin: &Vector3<f64>,
        out: &mut LocalFits,
    ) {
        let (w, h, sy) = (pf.w, pf.h, self.sy);
        for p in rows.start * w..rows.end * w {
            let Some(factor) = self.factor(out.states[p]) else {
                continue;
            };
            let (i, [ra, rb, ca, cb]) = (p / w, self.window(p, w, h));
            let jump = (ra..rb).any(|r| {
                let down = r < i + sy && r + 1 < h;
                out.jump_right[r * w + ca..r * w + cb - 1].contains(&true)
                    || (down && out.jump_down[r * w + ca..r * w + cb].contains(&true))
            });
            if jump {
                continue;
            }
            // Each column's sum over the window's rows, the columns' sums added in order.
            let mut m = [0.0f64; 11];
            for c in ca..cb {
                let mut col = [0.0f64; 11];
                for r in ra..rb {
                    let q = r * w + c;
                    if pf.cloud.valid[q] {
                        let x = pf.cloud.point(q) - origin;
                        let v = point_moments(&x, pf.cloud.sigma_m(q));
                        for k in 0..11 {
                            col[k] += v[k];
                        }
                    }
                }
                for k in 0..11 {
                    m[k] += col[k];
                }
            }
            self.accept(pf, p, factor, &m, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{back_project, back_project_into};
    use crate::synthetic::{Camera, Scene, render, without_returns_outside};
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn frame(width: usize, height: usize, seed: u64) -> RangeFrame {
        let cam = Camera {
            width,
            height,
            ..Camera::default()
        };
        render(
            &Scene::box_on_wall(),
            &cam,
            &mut StdRng::seed_from_u64(seed),
        )
        .frame
    }

    /// The channels of pixel (i, j)'s window (clipped by the image) about `o`, summed
    /// directly.
    fn direct_window_sums(pf: &PixelFits<'_>, i: usize, j: usize, o: &Vector3<f64>) -> Channels {
        let mut s = [0.0; CH];
        for r in i.saturating_sub(pf.hy)..(i + pf.hy + 1).min(pf.h) {
            for c in j.saturating_sub(pf.hx)..(j + pf.hx + 1).min(pf.w) {
                let q = r * pf.w + c;
                if pf.cloud.valid[q] {
                    let v = pf.channels(q, o);
                    for k in 0..CH {
                        s[k] += v[k];
                    }
                }
            }
        }
        s
    }

    /// How `fit_cells` refits step and roof pixels in this thread's tests.
    #[derive(Clone, Copy)]
    pub(super) enum Refit {
        /// [`SecondScale::refit`] (as outside tests).
        Cached,
        /// [`SecondScale::refit_direct`].
        Direct,
        /// No second scale.
        None,
    }

    thread_local! {
        pub(super) static REFIT: std::cell::Cell<Refit> = const { std::cell::Cell::new(Refit::Cached) };
    }

    #[test]
    fn second_scale_refit_equals_the_direct_refit() {
        // Law: the refit's per-column caches of jump flags and moment sums give exactly the
        // states and fits of summing every window pixel by pixel (column by column), at several
        // window sizes (3x3 to 7x5 second-scale windows), with occluding steps, silhouettes and
        // holes.
        let frames = [
            frame(120, 90, 11),
            frame(64, 48, 12),
            without_returns_outside(frame(120, 90, 13), |i, j| (i / 7 + j / 13) % 3 == 0),
            without_returns_outside(frame(120, 90, 14), |i, j| i > 30 || j < 50),
        ];
        let radii = [(2, 0.0), (4, 0.0), (2, 0.02)];
        let mut refitted = 0;
        for f in &frames {
            for &(radius, angle) in &radii {
                let params = SegmentationParams {
                    window_radius_px: radius,
                    window_half_angle_rad: angle,
                    ..SegmentationParams::default()
                };
                let cloud = back_project(f);
                let cached = local_fits(f, &cloud, &params);
                REFIT.with(|c| c.set(Refit::Direct));
                let direct = local_fits(f, &cloud, &params);
                REFIT.with(|c| c.set(Refit::None));
                let without = local_fits(f, &cloud, &params);
                REFIT.with(|c| c.set(Refit::Cached));
                let first_difference = (0..cached.states.len()).find(|&p| {
                    cached.states[p] != direct.states[p]
                        || cached.normals[p] != direct.normals[p]
                        || cached.residual_m2[p].to_bits() != direct.residual_m2[p].to_bits()
                        || cached.expected_m2[p].to_bits() != direct.expected_m2[p].to_bits()
                        || cached.normal_var_rad2[p].to_bits()
                            != direct.normal_var_rad2[p].to_bits()
                });
                assert_eq!(
                    first_difference, None,
                    "{}x{} radius {radius} angle {angle}",
                    f.width, f.height
                );
                refitted += without
                    .states
                    .iter()
                    .zip(&cached.states)
                    .filter(|(a, b)| a != b)
                    .count();
            }
        }
        // The frames exercise the refit: pixels it turns flat.
        assert!(refitted > 100, "{refitted}");
    }

    fn assert_same(a: &LocalFits, b: &LocalFits) {
        assert_eq!(a.window, b.window);
        assert_eq!(a.states, b.states);
        assert_eq!(a.normals, b.normals);
        assert_eq!(a.residual_m2, b.residual_m2);
        assert_eq!(a.expected_m2, b.expected_m2);
        assert_eq!(a.normal_var_rad2, b.normal_var_rad2);
        assert_eq!(a.jump_right, b.jump_right);
        assert_eq!(a.jump_down, b.jump_down);
        assert_eq!(a.plane_cell, b.plane_cell);
    }

    #[test]
    fn reused_buffers_give_the_fresh_result() {
        // Law: local_fits_into / back_project_into with buffers left by another frame (of
        // another size) give exactly what the allocating entry points give.
        let params = SegmentationParams::default();
        let mut cloud = Cloud::default();
        let mut scratch = LocalScratch::default();
        let mut out = LocalFits::default();
        // Some frames have returns in parts only: the cells without return change from frame
        // to frame at one size (the outputs' cells still holding "no fit" from the frame
        // before are not rewritten).
        let frames = [
            frame(120, 90, 1),
            frame(64, 48, 2),
            without_returns_outside(frame(120, 90, 3), |i, j| {
                (20..45).contains(&i) && (30..70).contains(&j)
            }),
            without_returns_outside(frame(120, 90, 4), |i, j| i > 60 || j < 9),
            without_returns_outside(frame(120, 90, 5), |i, j| (i / 7 + j / 13) % 3 == 0),
            without_returns_outside(frame(120, 90, 6), |i, j| {
                (20..45).contains(&i) && (30..70).contains(&j)
            }),
            frame(120, 90, 7),
        ];
        for f in &frames {
            back_project_into(f, &mut cloud);
            local_fits_into(f, &cloud, &params, &mut scratch, &mut out);
            let fresh_cloud = back_project(f);
            assert_eq!(cloud.points, fresh_cloud.points);
            assert_eq!(cloud.rays, fresh_cloud.rays);
            let fresh = local_fits(f, &fresh_cloud, &params);
            assert!(fresh.states.contains(&STATE_FLAT));
            assert_same(&out, &fresh);
        }
    }

    #[test]
    fn jump_images_follow_the_pixel_rule() {
        // Law: a valid pixel jumps to its right (lower) neighbour when that one has no return
        // or their ranges differ by more than `jump_threshold` at the nearer range, one pixel
        // of pitch; `jump_any` marks a valid pixel with a jump to or from a 4-neighbour, or a
        // 4-neighbour without return. On frames with rows and columns without any return
        // (which the passes skip) and returns at the image border.
        let params = SegmentationParams::default();
        let frames = [
            frame(60, 40, 1),
            without_returns_outside(frame(60, 40, 2), |i, j| {
                (5..20).contains(&i) && (j < 12 || (30..45).contains(&j))
            }),
            without_returns_outside(frame(60, 40, 3), |i, j| {
                i == 0 || j == 59 || (i + j) % 5 != 0
            }),
        ];
        for f in &frames {
            let (w, h) = (f.width, f.height);
            let cloud = back_project(f);
            let mut scratch = LocalScratch::default();
            let mut out = LocalFits::default();
            local_fits_into(f, &cloud, &params, &mut scratch, &mut out);
            let v = &cloud.valid;
            let jump = |p: usize, q: usize, pitch: f64| {
                let (r, rq) = (f64::from(f.range_m[p]), f64::from(f.range_m[q]));
                let (s, sq) = (cloud.sigma_m(p), cloud.sigma_m(q));
                !v[q] || (r - rq).abs() > jump_threshold(&params, r.min(rq), s, sq, pitch, 1.0)
            };
            let mut jumps = 0;
            for i in 0..h {
                for j in 0..w {
                    let p = i * w + j;
                    let right = v[p] && j + 1 < w && jump(p, p + 1, f.pixel_pitch_rad(0, j).0);
                    let down = v[p] && i + 1 < h && jump(p, p + w, f.pixel_pitch_rad(i, 0).1);
                    assert_eq!(out.jump_right[p], right, "right of ({i}, {j})");
                    assert_eq!(out.jump_down[p], down, "below ({i}, {j})");
                    let any = v[p]
                        && (right
                            || down
                            || (j > 0 && (out.jump_right[p - 1] || !v[p - 1]))
                            || (i > 0 && (out.jump_down[p - w] || !v[p - w])));
                    assert_eq!(scratch.jump_any[p] == 1, any, "any at ({i}, {j})");
                    jumps += right as usize;
                }
            }
            assert!(jumps > 10);
        }
    }

    #[test]
    fn row_ray_basis_reproduces_the_rays() {
        // Law: rays[i w + j] is sin(az_j) a_i + cos(az_j) b_i + c_i rounded to f32, of unit
        // length to f32 rounding, and ray_dot equals the dot product with the stored ray up to
        // that rounding; point_ray_at gives the stored point and ray of a pixel with a return
        // bit for bit. The platform turns during the scan: every row has a basis of its own.
        let cam = Camera {
            width: 40,
            height: 30,
            scan_duration_s: 1.0,
            platform_rate_rad_s: Vector3::new(0.05, -0.08, 0.03),
            ..Camera::default()
        };
        let f = render(&Scene::box_on_wall(), &cam, &mut StdRng::seed_from_u64(5)).frame;
        let cloud = back_project(&f);
        assert_ne!(cloud.row_ray_basis[0], cloud.row_ray_basis[29]);
        let n = Vector3::new(0.3, -0.5, 0.8).normalize();
        let mut with_return = 0;
        for i in 0..30 {
            for j in 0..40 {
                let p = i * 40 + j;
                if cloud.valid[p] {
                    let (x, ray) = cloud.point_ray_at(f.range_m[p], i, j);
                    assert_eq!((x, ray), (cloud.point(p), cloud.ray(p)), "at ({i}, {j})");
                    assert_eq!(cloud.ray_at(i, j), ray);
                    with_return += 1;
                }
                let [a, b, c] = cloud.row_ray_basis[i];
                let (sa, ca) = cloud.column_sin_cos[j];
                let d = cloud.ray(i * 40 + j);
                assert_eq!(
                    cloud.rays[i * 40 + j],
                    Vector3::new(
                        sa * a.x + ca * b.x + c.x,
                        sa * a.y + ca * b.y + c.y,
                        sa * a.z + ca * b.z + c.z,
                    )
                    .cast::<f32>()
                );
                assert!((d.norm() - 1.0).abs() < 2e-7);
                assert!((cloud.ray_dot(&n, i, j) - n.dot(&d)).abs() < 2e-7);
            }
        }
        assert!(with_return > 600, "{with_return} pixels with a return");
    }

    #[test]
    fn box_sum_fits_equal_direct_window_fits() {
        // Brute-force reference: each pixel's window summed directly about the pixel's own
        // point, then the same decision. fit_region's box sums (a row prefix about the region
        // origin, a ring of row sums sliding down the image) agree to f64 rounding: the moments
        // about an origin ~1 m from the points lose ~1e-16 x (1 m)^2 x (~100 summed terms) =
        // 1e-14 m^2, against residuals of ~1e-6 m^2 (1 mm noise) and in-plane spreads of
        // ~1e-4 m^2, hence 1e-12 m^2 + 1e-6 relative on the variances and 1e-6 on the normals.
        // States must be identical (no window lies within 1e-6 of a threshold here).
        let (w, h) = (70usize, 50usize);
        let f = frame(w, h, 7);
        let cloud = back_project(&f);
        let jump_any: Vec<u8> = (0..w * h).map(|k| (k % 11 == 0) as u8).collect();
        let mut spans = Vec::new();
        row_spans(&cloud.valid, w, &mut spans);
        let floor2 = 1e-6;
        for (hx, hy) in [(2usize, 2usize), (3, 2), (2, 4)] {
            let pf = PixelFits {
                w,
                h,
                hx,
                hy,
                min_points: 9.0,
                floor2,
                support1: 25.0 / ((2 * hx + 1) * (2 * hy + 1)) as f64,
                flat_factor: 3.0,
                cloud: &cloud,
                jump_any: &jump_any,
                row_span: &spans,
            };
            let mut fast = LocalFits::default();
            grow_outputs(&mut fast, w * h, floor2);
            let mut reference = fast.clone();
            pf.fit_region(
                0,
                h,
                0,
                w,
                &cloud.origin,
                &mut FitScratch::default(),
                &mut fast,
            );
            let mut counts = [0usize; 4];
            for i in 0..h {
                for j in 0..w {
                    let p = i * w + j;
                    if !cloud.valid[p] {
                        assert_eq!(fast.states[p], STATE_INVALID);
                        assert!(fast.residual_m2[p].is_infinite());
                        continue;
                    }
                    let s = direct_window_sums(&pf, i, j, &cloud.point(p));
                    pf.decide(p, &s, &cloud.ray(p), &mut reference);
                    assert_eq!(
                        fast.states[p], reference.states[p],
                        "hx {hx} hy {hy} ({i}, {j})"
                    );
                    counts[fast.states[p] as usize] += 1;
                    for (a, b) in [
                        (fast.residual_m2[p], reference.residual_m2[p]),
                        (fast.expected_m2[p], reference.expected_m2[p]),
                        (fast.normal_var_rad2[p], reference.normal_var_rad2[p]),
                    ] {
                        assert!(
                            a == b || (a - b).abs() <= 1e-12 + 1e-6 * b.abs(),
                            "hx {hx} hy {hy} ({i}, {j}): {a} vs {b}"
                        );
                    }
                    if fast.states[p] == STATE_FLAT {
                        let d = (fast.normals[p] - reference.normals[p]).norm();
                        assert!(d <= 1e-6, "hx {hx} hy {hy} ({i}, {j}): normal off by {d}");
                    }
                }
            }
            // Flat and non-flat windows both occur (the comparison covers both decisions).
            assert!(counts[STATE_FLAT as usize] > 100, "{counts:?}");
            assert!(
                counts[STATE_STEP as usize] + counts[STATE_ROOF as usize] > 10,
                "{counts:?}"
            );
        }
    }

    #[test]
    fn strip_block_sums_equal_direct_block_sums() {
        // The block column sums assembled from strips (previous strip's tail + strip + next
        // strip's head) equal the sums of the block's rows, for every row of cells, including
        // a last strip shorter than the window radius.
        // Columns and rows without any return (skipped by the strip sums) included.
        let f = without_returns_outside(frame(50, 37, 4), |i, j| {
            (3..30).contains(&i) && !(10..20).contains(&j)
        });
        let cloud = back_project(&f);
        let jump_any: Vec<u8> = (0..50 * 37).map(|k| (k % 7 == 0) as u8).collect();
        let mut spans = Vec::new();
        row_spans(&cloud.valid, 50, &mut spans);
        for (cell, hy) in [(8usize, 2usize), (8, 7), (5, 4), (4, 4)] {
            let pf = PixelFits {
                w: 50,
                h: 37,
                hx: 2,
                hy,
                min_points: 9.0,
                floor2: 1e-6,
                support1: 1.0,
                flat_factor: 3.0,
                cloud: &cloud,
                jump_any: &jump_any,
                row_span: &spans,
            };
            let o = cloud.origin;
            let mut s = Strips::default();
            reset(&mut s.prev_tail, 50, [0.0; CH]);
            pf.strip_sums(
                0,
                cell.min(37),
                &o,
                &mut s.next_all,
                &mut s.next_head,
                &mut s.next_tail,
            );
            for r0 in (0..37).step_by(cell) {
                let r1 = (r0 + cell).min(37);
                std::mem::swap(&mut s.cur_all, &mut s.next_all);
                std::mem::swap(&mut s.cur_tail, &mut s.next_tail);
                if r1 < 37 {
                    pf.strip_sums(
                        r1,
                        (r1 + cell).min(37),
                        &o,
                        &mut s.next_all,
                        &mut s.next_head,
                        &mut s.next_tail,
                    );
                } else {
                    reset(&mut s.next_head, 50, [0.0; CH]);
                }
                let mut direct = vec![[0.0; CH]; 50];
                for r in r0.saturating_sub(hy)..(r1 + hy).min(37) {
                    pf.add_row(r, &o, &mut direct);
                }
                for j in 0..50 {
                    for k in 0..CH {
                        let strips = s.prev_tail[j][k] + s.cur_all[j][k] + s.next_head[j][k];
                        let d = direct[j][k];
                        assert!(
                            (strips - d).abs() <= 1e-9 * (1.0 + d.abs()),
                            "cell {cell} hy {hy} row {r0} col {j} channel {k}: {strips} vs {d}"
                        );
                    }
                }
                std::mem::swap(&mut s.prev_tail, &mut s.cur_tail);
            }
        }
    }

    #[test]
    fn row_decisions_equal_pixel_decisions_bit_for_bit() {
        // decide_row (stages over a row) and decide (one pixel) do the same arithmetic in the
        // same order: every output bit is the same, for flat, roof and step windows, windows
        // with too few points, windows without a plane (collinear points) and pixels
        // without a return.
        let (w, h) = (70usize, 50usize);
        // Pixels without a return: scattered, and a block (windows with too few points).
        let f = without_returns_outside(frame(w, h, 9), |i, j| {
            (i * w + j) % 17 != 0 && !((20..30).contains(&i) && (5..15).contains(&j))
        });
        let cloud = back_project(&f);
        let jump_any: Vec<u8> = (0..w * h).map(|k| (k % 13 == 0) as u8).collect();
        let mut spans = Vec::new();
        row_spans(&cloud.valid, w, &mut spans);
        let (hx, hy) = (2usize, 2usize);
        let pf = PixelFits {
            w,
            h,
            hx,
            hy,
            min_points: 12.0,
            floor2: 1e-6,
            support1: 1.0,
            flat_factor: 3.0,
            cloud: &cloud,
            jump_any: &jump_any,
            row_span: &spans,
        };
        let bits = |o: &LocalFits, p: usize| {
            (
                o.states[p],
                o.normals[p].map(f32::to_bits),
                o.residual_m2[p].to_bits(),
                o.expected_m2[p].to_bits(),
                o.normal_var_rad2[p].to_bits(),
            )
        };
        let (mut row_fits, mut pixel_fits) = (LocalFits::default(), LocalFits::default());
        grow_outputs(&mut row_fits, w * h, pf.floor2);
        grow_outputs(&mut pixel_fits, w * h, pf.floor2);
        let mut batch = Batch::default();
        let mut counts = [0usize; 4];
        let mut collinear = 0;
        for i in 0..h {
            // Window sums about the image origin, directly.
            let mut sums: Vec<Channels> = (0..w)
                .map(|j| direct_window_sums(&pf, i, j, &cloud.origin))
                .collect();
            // Every seventh window of the row replaced by 15 points on a line (no plane).
            for j in (i % 7..w).step_by(7) {
                let mut m = [0.0; CH];
                for t in 0..15 {
                    let x = Vector3::new(0.01, 0.02, -0.005) * t as f64;
                    let v = point_moments(&x, 0.001);
                    for k in 0..11 {
                        m[k] += v[k];
                    }
                }
                sums[j] = m;
                collinear += 1;
            }
            pf.decide_row(i, 0, w, &sums, &mut batch, &mut row_fits);
            for j in 0..w {
                let p = i * w + j;
                if cloud.valid[p] {
                    // The ray from the row's basis in f64, as fit_region gives it.
                    let [a, b, c] = cloud.row_ray_basis[i];
                    let (sa, ca) = cloud.column_sin_cos[j];
                    let ray = a * sa + b * ca + c;
                    pf.decide(p, &sums[j], &ray, &mut pixel_fits);
                } else {
                    pixel_fits.states[p] = STATE_INVALID;
                    no_plane(&mut pixel_fits, p, pf.floor2);
                }
                assert_eq!(bits(&row_fits, p), bits(&pixel_fits, p), "({i}, {j})");
                counts[row_fits.states[p] as usize] += 1;
            }
        }
        assert!(collinear > 100);
        // Every state occurs, and windows with a plane and without one.
        assert!(counts.iter().all(|&c| c > 20), "{counts:?}");
        let no_plane_valid = (0..w * h)
            .filter(|&p| cloud.valid[p] && row_fits.residual_m2[p].is_infinite())
            .count();
        let fitted = (0..w * h)
            .filter(|&p| row_fits.residual_m2[p].is_finite())
            .count();
        assert!(
            no_plane_valid > 100 && fitted > 1000,
            "{no_plane_valid} {fitted}"
        );
    }
}
