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

    // Reference point for numerical conditioning of the moments.
    let origin = cloud.origin;

    // Horizontal window sums of each row, kept in a ring of 2h+1 rows.
    let ring_len = 2 * hr + 1;
    let mut ring = vec![0.0f64; ring_len * w * CH];
    let mut prefix = vec![0.0f64; (w + 1) * CH];
    let row_sums = |i: usize, out: &mut [f64], prefix: &mut [f64]| {
        prefix[..CH].iter_mut().for_each(|v| *v = 0.0);
        for j in 0..w {
            let p = i * w + j;
            let (src, dst) = prefix.split_at_mut((j + 1) * CH);
            let prev = &src[j * CH..];
            let cur = &mut dst[..CH];
            if cloud.valid[p] {
                let x = cloud.points[p] - origin;
                let s = sig[p];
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
                    s * s,
                    jump_any[p],
                ];
                for c in 0..CH {
                    cur[c] = prev[c] + v[c];
                }
            } else {
                cur.copy_from_slice(&prev[..CH]);
            }
        }
        for j in 0..w {
            let lo = j.saturating_sub(hx);
            let hi = (j + hx + 1).min(w);
            for c in 0..CH {
                out[j * CH + c] = prefix[hi * CH + c] - prefix[lo * CH + c];
            }
        }
    };

    let mut states = vec![STATE_INVALID; n];
    let mut normals = vec![Vector3::zeros(); n];
    let mut residual_m2 = vec![f64::INFINITY; n];
    let mut expected_m2 = vec![floor2; n];
    let mut normal_var_rad2 = vec![f64::INFINITY; n];
    // Vertical window sums, kept incrementally: add the row entering the window, subtract the
    // row leaving it (its ring slot is the one the entering row overwrites).
    let mut sums = vec![0.0f64; w * CH];
    for i in 0..hr.min(h) {
        let (a, b) = (i % ring_len * w * CH, (i % ring_len + 1) * w * CH);
        row_sums(i, &mut ring[a..b], &mut prefix);
        for (s, v) in sums.iter_mut().zip(&ring[a..b]) {
            *s += *v;
        }
    }
    for i in 0..h {
        if i > hr {
            let leaving = i - hr - 1;
            let a = leaving % ring_len * w * CH;
            for (s, v) in sums.iter_mut().zip(&ring[a..a + w * CH]) {
                *s -= *v;
            }
        }
        let next = i + hr;
        if next < h {
            let (a, b) = (next % ring_len * w * CH, (next % ring_len + 1) * w * CH);
            row_sums(next, &mut ring[a..b], &mut prefix);
            for (s, v) in sums.iter_mut().zip(&ring[a..b]) {
                *s += *v;
            }
        }
        for j in 0..w {
            let p = i * w + j;
            if !cloud.valid[p] {
                continue;
            }
            let s = &sums[j * CH..(j + 1) * CH];
            let cnt = s[0];
            if cnt < window.min_points as f64 {
                states[p] = STATE_STEP;
                continue;
            }
            let inv = 1.0 / cnt;
            let m = Vector3::new(s[1] * inv, s[2] * inv, s[3] * inv);
            let cxx = s[4] * inv - m.x * m.x;
            let cxy = s[5] * inv - m.x * m.y;
            let cxz = s[6] * inv - m.x * m.z;
            let cyy = s[7] * inv - m.y * m.y;
            let cyz = s[8] * inv - m.y * m.z;
            let czz = s[9] * inv - m.z * m.z;
            let ray = cloud.rays[p];
            let Some((l3, l2, mut nrm)) = smallest_eigen_fast(cxx, cxy, cxz, cyy, cyz, czz, &ray)
            else {
                states[p] = if s[11] > 0.5 { STATE_STEP } else { STATE_ROOF };
                continue;
            };
            if nrm.dot(&ray) > 0.0 {
                nrm = -nrm;
            }
            let cosi = nrm.dot(&ray).abs();
            let expected = s[10] * inv * cosi * cosi + floor2;
            normals[p] = nrm;
            residual_m2[p] = l3;
            expected_m2[p] = expected;
            normal_var_rad2[p] = expected / (cnt * l2.max(1e-300));
            // A window whose points are (nearly) collinear has no plane: its in-plane spread
            // must exceed the noise, as much as a full `window_radius_px` window's would (an
            // enlarged window of N points determines its normal as well with N0/N of that).
            let planar_support = l2 > support1 * (2.0 * l3).max(expected);
            if planar_support && l3 <= params.flat_residual_factor * expected {
                states[p] = STATE_FLAT;
            } else if s[11] > 0.5 {
                states[p] = STATE_STEP;
            } else {
                states[p] = STATE_ROOF;
            }
        }
    }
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
                let inv = 1.0 / m[0];
                let c = Vector3::new(m[1] * inv, m[2] * inv, m[3] * inv);
                let ray = cloud.rays[p];
                let Some((l3, l2, mut nrm)) = smallest_eigen_fast(
                    m[4] * inv - c.x * c.x,
                    m[5] * inv - c.x * c.y,
                    m[6] * inv - c.x * c.z,
                    m[7] * inv - c.y * c.y,
                    m[8] * inv - c.y * c.z,
                    m[9] * inv - c.z * c.z,
                    &ray,
                ) else {
                    continue;
                };
                if nrm.dot(&ray) > 0.0 {
                    nrm = -nrm;
                }
                let cosi = nrm.dot(&ray);
                let expected = m[10] * inv * cosi * cosi + floor2;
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
    }
}
