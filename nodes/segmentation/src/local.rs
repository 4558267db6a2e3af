//! VISTA phase 1: local plane estimates and the state-labelled map.
//!
//! For every pixel the points of its (2h+1)^2 window are fitted by a plane in O(1) per pixel:
//! the first and second moments of the window come from separable box sums (a row prefix sum,
//! then a ring of 2h+1 row sums), the plane normal is the eigenvector of the smallest eigenvalue
//! of the window's scatter matrix (closed form), and that eigenvalue is the mean squared
//! point-to-plane residual. The paper's rule is applied to it: **flat** where the points fit the
//! local plane within the range-noise model, otherwise a discontinuity — **step** where the range
//! jumps inside the window, **roof** where it does not; **invalid** where there is no return.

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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

/// Per-pixel result of phase 1.
#[derive(Clone, Debug)]
pub struct LocalFits {
    /// The window used.
    pub window: Window,
    /// State of every pixel (`STATE_*`).
    pub states: Vec<u8>,
    /// Unit normal of the local plane, towards the sensor (zero where no fit).
    pub normals: Vec<Vector3<f64>>,
    /// Mean squared residual of the local plane fit [m^2] (infinite where no fit).
    pub residual_m2: Vec<f64>,
    /// Predicted point-to-plane variance of one point in the window [m^2], floor included.
    pub expected_m2: Vec<f64>,
    /// Variance of the local normal's direction per tangent axis [rad^2], from the noise model:
    /// `expected / (count * lambda_2)`.
    pub normal_var_rad2: Vec<f64>,
    /// True where pixel p has a range jump to its right neighbour (or to no return).
    pub jump_right: Vec<bool>,
    /// Same for the lower neighbour.
    pub jump_down: Vec<bool>,
    /// 1 + index of the fast-path cell whose block plane pixel p carries, 0 where the pixel was
    /// fitted alone (two pixels with the same non-zero value lie on one plane, no jump between).
    pub plane_cell: Vec<u32>,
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
fn jump_threshold_tan(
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
    let j00 = a11 * a22 - a12 * a12;
    let j01 = a02 * a12 - a01 * a22;
    let j02 = a01 * a12 - a02 * a11;
    let j11 = a00 * a22 - a02 * a02;
    let j12 = a01 * a02 - a00 * a12;
    let j22 = a00 * a11 - a01 * a01;
    let mul = |v: &Vector3<f64>| {
        Vector3::new(
            j00 * v.x + j01 * v.y + j02 * v.z,
            j01 * v.x + j11 * v.y + j12 * v.z,
            j02 * v.x + j12 * v.y + j22 * v.z,
        )
    };
    let mut v = mul(guess);
    let n1 = v.norm_squared();
    if n1.is_nan() || n1 <= 0.0 {
        return None;
    }
    v /= n1.sqrt();
    v = mul(&v);
    let n2 = v.norm_squared();
    if n2.is_nan() || n2 <= 0.0 {
        return None;
    }
    v /= n2.sqrt();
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

/// Per-pixel outputs of phase 1 while they are filled in.
struct Outputs {
    states: Vec<u8>,
    normals: Vec<Vector3<f64>>,
    residual_m2: Vec<f64>,
    expected_m2: Vec<f64>,
    normal_var_rad2: Vec<f64>,
}

/// Reusable buffers of [`PixelFits::fit_region`].
#[derive(Default)]
struct Scratch {
    prefix: Vec<f64>,
    ring: Vec<f64>,
    sums: Vec<f64>,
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
    jump_any: &'a [f64],
}

impl PixelFits<'_> {
    /// The channels of one pixel: 1, x, y, z, the six products, sigma^2, jump flag.
    #[inline(always)]
    fn channels(&self, q: usize, o: &Vector3<f64>) -> [f64; CH] {
        let x = self.cloud.points[q] - o;
        let s = self.cloud.sigma[q];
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
            s * s,
            self.jump_any[q],
        ]
    }

    /// Fast path of a cell (rows r0..r1, columns c0..c1): if its block (grown by the window
    /// radius) is all valid, holds no range jump and fits one plane within
    /// `factor` x the predicted variance, every pixel of the cell is flat with the block's
    /// plane. Returns false (and writes nothing) otherwise.
    #[allow(clippy::too_many_arguments)]
    fn fit_cell(
        &self,
        r0: usize,
        r1: usize,
        c0: usize,
        c1: usize,
        factor: f64,
        out: &mut Outputs,
    ) -> bool {
        let (w, cloud) = (self.w, self.cloud);
        let (br0, br1) = (r0.saturating_sub(self.hy), (r1 + self.hy).min(self.h));
        let (bc0, bc1) = (c0.saturating_sub(self.hx), (c1 + self.hx).min(w));
        let centre = (r0 + r1) / 2 * w + (c0 + c1) / 2;
        if !cloud.valid[centre] {
            return false;
        }
        let o = cloud.points[centre];
        let mut m = [0.0f64; CH];
        for r in br0..br1 {
            let row = r * w;
            for q in row + bc0..row + bc1 {
                if !cloud.valid[q] || self.jump_any[q] > 0.5 {
                    return false;
                }
                let v = self.channels(q, &o);
                for c in 0..CH - 1 {
                    m[c] += v[c];
                }
            }
        }
        let cnt = m[0];
        let ray = cloud.rays[centre];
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
        for r in r0..r1 {
            for p in r * w + c0..r * w + c1 {
                let c = nrm.dot(&cloud.rays[p]);
                let e = m[10] / cnt * c * c + self.floor2;
                out.states[p] = STATE_FLAT;
                out.normals[p] = nrm;
                out.residual_m2[p] = l3;
                out.expected_m2[p] = e;
                out.normal_var_rad2[p] = nvar;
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
        scratch: &mut Scratch,
        out: &mut Outputs,
    ) {
        let centre = (r0 + r1) / 2 * self.w + (c0 + c1) / 2;
        let o = if self.cloud.valid[centre] {
            self.cloud.points[centre]
        } else {
            *fallback
        };
        self.fit_region(r0, r1, c0, c1, &o, scratch, out);
    }

    /// Window sums of one image row for the columns c0..c1 (window clipped by the image).
    fn row_sums(
        &self,
        i: usize,
        c0: usize,
        c1: usize,
        o: &Vector3<f64>,
        prefix: &mut Vec<f64>,
        dst: &mut [f64],
    ) {
        let w = self.w;
        let s0 = c0.saturating_sub(self.hx);
        let s1 = (c1 + self.hx).min(w);
        prefix.clear();
        prefix.resize((s1 - s0 + 1) * CH, 0.0);
        for j in s0..s1 {
            let p = i * w + j;
            let k = j - s0;
            let (src, rest) = prefix.split_at_mut((k + 1) * CH);
            let prev = &src[k * CH..];
            let cur = &mut rest[..CH];
            if self.cloud.valid[p] {
                let v = self.channels(p, o);
                for c in 0..CH {
                    cur[c] = prev[c] + v[c];
                }
            } else {
                cur.copy_from_slice(prev);
            }
        }
        for j in c0..c1 {
            let lo = j.saturating_sub(self.hx) - s0;
            let hi = (j + self.hx + 1).min(w) - s0;
            let d = &mut dst[(j - c0) * CH..(j - c0 + 1) * CH];
            for c in 0..CH {
                d[c] = prefix[hi * CH + c] - prefix[lo * CH + c];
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
        scratch: &mut Scratch,
        out: &mut Outputs,
    ) {
        let (w, h, hy) = (self.w, self.h, self.hy);
        let cw = c1 - c0;
        let ring_len = 2 * hy + 1;
        let Scratch { prefix, ring, sums } = scratch;
        ring.clear();
        ring.resize(ring_len * cw * CH, 0.0);
        sums.clear();
        sums.resize(cw * CH, 0.0);
        let (mut lo, mut hi) = (r0.saturating_sub(hy), r0.saturating_sub(hy));
        for i in r0..r1 {
            let (want_lo, want_hi) = (i.saturating_sub(hy), (i + hy + 1).min(h));
            while lo < want_lo {
                let a = lo % ring_len * cw * CH;
                for (s, v) in sums.iter_mut().zip(&ring[a..a + cw * CH]) {
                    *s -= *v;
                }
                lo += 1;
            }
            while hi < want_hi {
                let a = hi % ring_len * cw * CH;
                let slot = &mut ring[a..a + cw * CH];
                self.row_sums(hi, c0, c1, o, prefix, slot);
                for (s, v) in sums.iter_mut().zip(slot.iter()) {
                    *s += *v;
                }
                hi += 1;
            }
            for j in c0..c1 {
                let p = i * w + j;
                if !self.cloud.valid[p] {
                    continue;
                }
                let s = &sums[(j - c0) * CH..(j - c0 + 1) * CH];
                self.decide(p, s, out);
            }
        }
    }

    /// The state of valid pixel `p` from its window sums `s`.
    #[inline]
    fn decide(&self, p: usize, s: &[f64], out: &mut Outputs) {
        let cnt = s[0];
        if cnt < self.min_points {
            out.states[p] = STATE_STEP;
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
        let ray = self.cloud.rays[p];
        let Some((l3, l2, mut nrm)) = smallest_eigen_fast(cxx, cxy, cxz, cyy, cyz, czz, &ray)
        else {
            out.states[p] = if s[11] > 0.5 { STATE_STEP } else { STATE_ROOF };
            return;
        };
        if nrm.dot(&ray) > 0.0 {
            nrm = -nrm;
        }
        let cosi = nrm.dot(&ray).abs();
        let expected = s[10] * inv * cosi * cosi + self.floor2;
        out.normals[p] = nrm;
        out.residual_m2[p] = l3;
        out.expected_m2[p] = expected;
        out.normal_var_rad2[p] = expected / (cnt * l2.max(1e-300));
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
}

/// Phase 1: local plane fits and the state image.
#[allow(clippy::needless_range_loop)]
pub fn local_fits(frame: &RangeFrame, cloud: &Cloud, params: &SegmentationParams) -> LocalFits {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    let window = Window::of(frame, params);
    let (hx, hr) = (window.hx, window.hy);
    let h0 = params.window_radius_px as f64;
    let support1 = (2.0 * h0 + 1.0).powi(2) / ((2 * hx + 1) * (2 * hr + 1)) as f64;
    let floor2 = params.residual_floor_m * params.residual_floor_m;

    let tan_max = params.max_incidence_angle_rad.tan();
    let az_pitch: Vec<f64> = (0..w).map(|j| frame.pixel_pitch_rad(0, j).0).collect();
    let el_pitch: Vec<f64> = (0..h).map(|i| frame.pixel_pitch_rad(i, 0).1).collect();
    let sig = &cloud.sigma;
    // Jumps between 4-neighbours.
    let mut jump_right = vec![false; n];
    let mut jump_down = vec![false; n];
    let mut jump_any = vec![0.0f64; n];
    for i in 0..h {
        for j in 0..w {
            let p = i * w + j;
            if !cloud.valid[p] {
                continue;
            }
            let (paz, pel) = (az_pitch[j], el_pitch[i]);
            let r = frame.range_m[p] as f64;
            let sp = sig[p];
            if j + 1 < w {
                let q = p + 1;
                let jump = !cloud.valid[q] || {
                    let rq = frame.range_m[q] as f64;
                    (r - rq).abs()
                        > jump_threshold_tan(params, tan_max, r.min(rq), sp, sig[q], paz, 1.0)
                };
                if jump {
                    jump_right[p] = true;
                    jump_any[p] = 1.0;
                    if cloud.valid[q] {
                        jump_any[q] = 1.0;
                    }
                }
            }
            if i + 1 < h {
                let q = p + w;
                let jump = !cloud.valid[q] || {
                    let rq = frame.range_m[q] as f64;
                    (r - rq).abs()
                        > jump_threshold_tan(params, tan_max, r.min(rq), sp, sig[q], pel, 1.0)
                };
                if jump {
                    jump_down[p] = true;
                    jump_any[p] = 1.0;
                    if cloud.valid[q] {
                        jump_any[q] = 1.0;
                    }
                }
            }
            // Jumps from invalid left/upper neighbours.
            if (j > 0 && !cloud.valid[p - 1]) || (i > 0 && !cloud.valid[p - w]) {
                jump_any[p] = 1.0;
            }
        }
    }

    // Reference point for numerical conditioning of the moments (of the second scale; each
    // region of the first uses a point of its own).
    let origin = cloud.origin;
    let mut out = Outputs {
        states: vec![STATE_INVALID; n],
        normals: vec![Vector3::zeros(); n],
        residual_m2: vec![f64::INFINITY; n],
        expected_m2: vec![floor2; n],
        normal_var_rad2: vec![f64::INFINITY; n],
    };
    let mut plane_cell = vec![0u32; n];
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
        jump_any: &jump_any,
    };
    let mut scratch = Scratch::default();
    let cell = params.cell_size_px as usize;
    if cell == 0 {
        pf.fit_region(0, h, 0, w, &origin, &mut scratch, &mut out);
    } else {
        let cell_factor = params.flat_residual_factor.min(CELL_RESIDUAL_FACTOR);
        for r0 in (0..h).step_by(cell) {
            let r1 = (r0 + cell).min(h);
            // Consecutive cells of this row that need per-pixel fits are fitted as one region
            // (the window's margin is then paid once per run, not once per cell).
            let mut run_start: Option<usize> = None;
            let mut c0 = 0;
            while c0 < w {
                let c1 = (c0 + cell).min(w);
                let any_valid =
                    (r0..r1).any(|r| cloud.valid[r * w + c0..r * w + c1].contains(&true));
                let flat = any_valid && pf.fit_cell(r0, r1, c0, c1, cell_factor, &mut out);
                if flat {
                    let id = (r0 / cell * w.div_ceil(cell) + c0 / cell + 1) as u32;
                    for r in r0..r1 {
                        plane_cell[r * w + c0..r * w + c1].fill(id);
                    }
                }
                let done = !any_valid || flat;
                match (done, run_start) {
                    (false, None) => run_start = Some(c0),
                    (true, Some(a)) => {
                        pf.fit_run(r0, r1, a, c0, &origin, &mut scratch, &mut out);
                        run_start = None;
                    }
                    _ => {}
                }
                c0 = c1;
            }
            if let Some(a) = run_start {
                pf.fit_run(r0, r1, a, w, &origin, &mut scratch, &mut out);
            }
        }
    }
    let Outputs {
        mut states,
        mut normals,
        mut residual_m2,
        mut expected_m2,
        mut normal_var_rad2,
    } = out;
    // Second scale: a step pixel's (2h+1)^2 window straddles a range jump, but the pixel itself
    // may lie on a surface (next to an occluding edge, or on a thin strut a few pixels across).
    // Roof pixels may be on a strongly curved surface (a strut a few pixels across). Refit those
    // pixels with a window of half the radius (3x3 with the 5x5 window); they are flat if that
    // window holds no range jump and fits a
    // plane within noise: step pixels with the usual factor, roof pixels only with a mean squared
    // residual no larger than the predicted variance (at pixel scale a crease can look nearly
    // flat, and must stay a roof).
    if hx.min(hr) > 1 {
        let (sx, sy) = (hx.div_ceil(2).min(hx - 1), hr.div_ceil(2).min(hr - 1));
        let area2 = (2 * sx + 1) * (2 * sy + 1);
        let min_pts = window.min_points.min((2 * area2).div_ceil(3));
        let support2 = 9.0 / area2 as f64;
        for i in 0..h {
            for j in 0..w {
                let p = i * w + j;
                let factor = match states[p] {
                    STATE_STEP => params.flat_residual_factor,
                    STATE_ROOF => params.flat_residual_factor.min(1.0),
                    _ => continue,
                };
                let mut m = [0.0f64; 11];
                let mut jump = false;
                for r in i.saturating_sub(sy)..(i + sy + 1).min(h) {
                    for c in j.saturating_sub(sx)..(j + sx + 1).min(w) {
                        let q = r * w + c;
                        if !cloud.valid[q] {
                            continue;
                        }
                        // Jumps between pixels of this window.
                        if (c + 1 < w && c < j + sx && jump_right[q])
                            || (r + 1 < h && r < i + sy && jump_down[q])
                        {
                            jump = true;
                        }
                        let x = cloud.points[q] - origin;
                        let v = [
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
                            sig[q] * sig[q],
                        ];
                        for k in 0..11 {
                            m[k] += v[k];
                        }
                    }
                }
                if jump || (m[0] as usize) < min_pts {
                    continue;
                }
                let ray = cloud.rays[p];
                let Some(MomentPlane {
                    l3,
                    l2,
                    normal: nrm,
                    expected_m2: expected,
                }) = MomentPlane::fit(&m[..], &ray, floor2)
                else {
                    continue;
                };
                if l2 > support2 * (2.0 * l3).max(expected) && l3 <= factor * expected {
                    states[p] = STATE_FLAT;
                    normals[p] = nrm;
                    residual_m2[p] = l3;
                    expected_m2[p] = expected;
                    normal_var_rad2[p] = expected / (m[0] * l2);
                }
            }
        }
    }
    LocalFits {
        window,
        states,
        normals,
        residual_m2,
        expected_m2,
        normal_var_rad2,
        jump_right,
        jump_down,
        plane_cell,
    }
}
