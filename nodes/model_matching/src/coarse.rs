//! Coarse centroid measurement for long-range acquisition (paper section 3: the sensor must measure range
//! over 0–5 mi, Table 1, while model matching needs the target resolved; attitude is required only within
//! 100 ft).
//!
//! At 1 km the 3 m box satellite covers about two pixels of a 256-pixel, 20° scan: no surface can be
//! segmented and no model matched, but range and bearing can still be measured. [`coarse_centroid`] finds
//! the target as the largest compact blob of range returns, takes the 3D centroid of its points and corrects
//! it for the visible-surface bias, with a covariance from the range noise, the pixel count and the
//! correction's own uncertainty:
//!
//! * **Blob**: 4-connected pixels with a return whose ranges differ from a neighbour's by at most
//!   `max(range_gap_min_m, range_gap_fraction × range)`; the blob with the most pixels is the target. It is
//!   refused when its extent (largest distance of a point from the centroid, doubled) exceeds
//!   `max_extent_m` or spans more than `max_angular_extent_rad` (resolved: model matching's to measure), when it touches the image border (truncated: its centroid is biased) or when it has
//!   fewer than `min_pixels`.
//! * **Centroid**: the mean of the blob's points `row_reference_from_scanner[i] · (r d)` (the scan model of
//!   `docs/architecture.md`); every pixel is one sample of the silhouette, so for a centrally symmetric body
//!   the lateral centroid is that of the silhouette, i.e. the projected body centre, up to pixel
//!   quantisation.
//! * **Visible-surface bias**: the points lie on the near side of the body, whose centre is deeper along
//!   the line of sight. With the silhouette area `A = Σ pixel footprints` and the equivalent radius
//!   `a = √(A/π)`, the centre is taken `2a/3` beyond the centroid (exact for a sphere: the mean depth of a
//!   hemisphere sampled uniformly in projection is `2a/3` in front of its centre; a cube face-on needs `a·0.89`,
//!   corner-on about `a·1.0`). Real targets are not convex solids: the box satellite's dark solar arrays lie
//!   in a plane through its origin, so when they return the visible centroid is already near the origin's
//!   depth, and their asymmetry (3.0 m and 2.0 m wings) moves the silhouette centre sideways. The
//!   correction's uncertainty is therefore the correction itself, `2a/3` (1σ: the centre lies between the
//!   visible centroid and `4a/3` beyond it), and the lateral covariance has a shape term `(a/2)²` (the origin
//!   need not be the silhouette's centre); fts_eval long_range_acquisition: single-frame errors 0.2–2 m,
//!   NEES median given in pose_kalman's README.
//! * **Covariance** (line of sight `u`, two lateral axes): along `u`,
//!   `max(mean σᵣ², sample variance of the ranges) / N + (2a/3)²` (σᵣ from the scanner's `range_sigma` image
//!   when given, else the scatter of the ranges alone); laterally, silhouette quantisation,
//!   `s² / (24 √N)` with `s` the pixel footprint at the blob's range (each silhouette edge quantised to a
//!   pixel, averaged over the √N rows or columns), plus the shape term `(a/2)²` and the mean range variance
//!   times the angular pixel pitch² (negligible).

use crate::scene::RangeFrame;
use nalgebra::{Matrix3, Vector3};

/// Parameters of the coarse centroid measurement (the node's `coarse.*` ROS parameters).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CoarseParams {
    /// Fewest pixels in the target blob, >= 1. Default 1.
    pub min_pixels: usize,
    /// Largest blob extent (twice the largest distance of a point from the centroid) taken as a compact
    /// target [m]. Default 30 (the library's largest model is about 10 m; a blob larger than this is scene
    /// structure, not a distant target).
    pub max_extent_m: f64,
    /// Largest angular extent (extent / mean range) of a blob taken as an unresolved target [rad].
    /// Default 0.05 (a 3 m body at 60 m): a larger blob is resolved, so it is model matching's to
    /// measure, and a large blob near the scanner (an obstacle, a strut by the arm) is not a distant
    /// target whose centroid would be a measurement of it.
    pub max_angular_extent_rad: f64,
    /// Neighbouring pixels belong to the same blob when their ranges differ by at most
    /// `max(range_gap_min_m, range_gap_fraction × range)`. Default 0.02 (2 %).
    pub range_gap_fraction: f64,
    /// See `range_gap_fraction` [m]. Default 1.0.
    pub range_gap_min_m: f64,
}

impl CoarseParams {
    /// Checks ranges; the error names the parameter, its value and the allowed range.
    pub fn validate(&self) -> Result<(), crate::params::ParamError> {
        let bad = |name: &'static str, v: String, allowed: &'static str| {
            Err(crate::params::ParamError {
                name,
                value: v,
                allowed,
            })
        };
        if self.min_pixels < 1 {
            return bad("coarse.min_pixels", self.min_pixels.to_string(), ">= 1");
        }
        if !(self.max_extent_m > 0.0 && self.max_extent_m <= 1e4) {
            return bad(
                "coarse.max_extent_m",
                self.max_extent_m.to_string(),
                "(0, 1e4]",
            );
        }
        if !(self.max_angular_extent_rad > 0.0
            && self.max_angular_extent_rad <= std::f64::consts::PI)
        {
            let v = self.max_angular_extent_rad.to_string();
            return bad("coarse.max_angular_extent_rad", v, "(0, pi]");
        }
        if !(0.0..=1.0).contains(&self.range_gap_fraction) {
            let v = self.range_gap_fraction.to_string();
            return bad("coarse.range_gap_fraction", v, "[0, 1]");
        }
        if !(0.0..=1e4).contains(&self.range_gap_min_m) {
            let v = self.range_gap_min_m.to_string();
            return bad("coarse.range_gap_min_m", v, "[0, 1e4]");
        }
        Ok(())
    }
}

impl Default for CoarseParams {
    fn default() -> Self {
        Self {
            min_pixels: 1,
            max_extent_m: 30.0,
            max_angular_extent_rad: 0.05,
            range_gap_fraction: 0.02,
            range_gap_min_m: 1.0,
        }
    }
}

/// Why no centroid was measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoarseError {
    /// The frame has no return at all.
    #[error("no range returns in the frame")]
    NoReturns,
    /// The largest blob is too small.
    #[error("largest blob has {pixels} pixels, fewer than min_pixels = {min}")]
    TooFewPixels {
        /// Pixels in the blob.
        pixels: usize,
        /// The minimum.
        min: usize,
    },
    /// The largest blob is not compact.
    #[error(
        "largest blob is {extent_m:.1} m across, more than max_extent_m = {max_m} (not a compact target)"
    )]
    NotCompact {
        /// Its extent [m].
        extent_m: f64,
        /// The limit [m].
        max_m: f64,
    },
    /// The largest blob is resolved (large in the image): not an unresolved distant target.
    #[error(
        "largest blob spans {angle_rad:.3} rad, more than max_angular_extent_rad = {max_rad} (resolved: for model matching)"
    )]
    Resolved {
        /// Its angular extent [rad].
        angle_rad: f64,
        /// The limit [rad].
        max_rad: f64,
    },
    /// The largest blob touches the image border.
    #[error("largest blob touches the image border (truncated target: centroid biased)")]
    Truncated,
    /// `range_sigma_m` has the wrong size.
    #[error("range_sigma has {got} pixels, the range image {expected}")]
    SigmaSize {
        /// Its length.
        got: usize,
        /// The range image's.
        expected: usize,
    },
}

/// A coarse (position-only) measurement of the target centre.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseMeasurement {
    /// Estimated target centre in the optical reference frame [m].
    pub position_m: Vector3<f64>,
    /// Its covariance [m²].
    pub covariance_m2: Matrix3<f64>,
    /// Centroid of the visible points, before the bias correction [m].
    pub visible_centroid_m: Vector3<f64>,
    /// The correction applied along the line of sight [m].
    pub depth_correction_m: f64,
    /// Pixels in the blob.
    pub pixels: usize,
    /// Blob extent [m].
    pub extent_m: f64,
    /// Mean range of the blob [m].
    pub mean_range_m: f64,
}

/// The coarse centroid of the target in `frame` (see the module documentation). `range_sigma_m`: the
/// scanner's per-pixel range 1σ (`scanner/range_sigma`), same layout as the range image, if available.
///
/// # Errors
/// [`CoarseError`] saying why no compact target blob was found.
pub fn coarse_centroid(
    frame: &RangeFrame,
    range_sigma_m: Option<&[f32]>,
    params: &CoarseParams,
) -> Result<CoarseMeasurement, CoarseError> {
    let (w, h) = (frame.width, frame.height);
    if let Some(s) = range_sigma_m
        && s.len() != w * h
    {
        return Err(CoarseError::SigmaSize {
            got: s.len(),
            expected: w * h,
        });
    }
    // Connected components (4-neighbours, range continuity), flood fill with an explicit stack.
    let mut label = vec![u32::MAX; w * h];
    let mut best: Option<(u32, Vec<usize>)> = None;
    let mut stack = Vec::new();
    let mut next = 0u32;
    for start in 0..w * h {
        if label[start] != u32::MAX || frame.range(start / w, start % w).is_none() {
            continue;
        }
        let mut members = Vec::new();
        label[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            members.push(i);
            let (r, c) = (i / w, i % w);
            let ri = frame.range(r, c).unwrap_or(f64::NAN);
            let gap = params.range_gap_min_m.max(params.range_gap_fraction * ri);
            let mut visit = |rr: usize, cc: usize| {
                let j = rr * w + cc;
                if label[j] == u32::MAX
                    && let Some(rj) = frame.range(rr, cc)
                    && (rj - ri).abs() <= gap
                {
                    label[j] = next;
                    stack.push(j);
                }
            };
            if r > 0 {
                visit(r - 1, c);
            }
            if r + 1 < h {
                visit(r + 1, c);
            }
            if c > 0 {
                visit(r, c - 1);
            }
            if c + 1 < w {
                visit(r, c + 1);
            }
        }
        if best.as_ref().is_none_or(|(_, b)| members.len() > b.len()) {
            best = Some((next, members));
        }
        next += 1;
    }
    let (_, members) = best.ok_or(CoarseError::NoReturns)?;
    let n = members.len();
    if n < params.min_pixels.max(1) {
        return Err(CoarseError::TooFewPixels {
            pixels: n,
            min: params.min_pixels.max(1),
        });
    }
    if members
        .iter()
        .any(|&i| i / w == 0 || i / w + 1 == h || i % w == 0 || i % w + 1 == w)
    {
        return Err(CoarseError::Truncated);
    }
    let nf = n as f64;
    let mut centroid = Vector3::zeros();
    let mut ranges = Vec::with_capacity(n);
    let mut sigma2_sum = 0.0;
    for &i in &members {
        let (r, c) = (i / w, i % w);
        let rg = frame.range(r, c).unwrap_or(0.0);
        centroid += frame.direction(r, c) * rg;
        ranges.push(rg);
        if let Some(s) = range_sigma_m {
            let si = f64::from(s[i]);
            if si.is_finite() && si > 0.0 {
                sigma2_sum += si * si;
            }
        }
    }
    centroid /= nf;
    let extent_m = 2.0
        * members
            .iter()
            .zip(&ranges)
            .map(|(&i, rg)| (frame.direction(i / w, i % w) * *rg - centroid).norm())
            .fold(0.0, f64::max);
    if extent_m > params.max_extent_m {
        return Err(CoarseError::NotCompact {
            extent_m,
            max_m: params.max_extent_m,
        });
    }
    let mean_range = ranges.iter().sum::<f64>() / nf;
    let angle_rad = extent_m / mean_range.max(1e-9);
    if angle_rad > params.max_angular_extent_rad {
        return Err(CoarseError::Resolved {
            angle_rad,
            max_rad: params.max_angular_extent_rad,
        });
    }
    let range_var = ranges.iter().map(|r| (r - mean_range).powi(2)).sum::<f64>() / nf;
    let mean_sigma2 = sigma2_sum / nf;
    // Angular pixel pitch (mean spacing of the scan angles) and footprint at the blob's range.
    let pitch = |v: &[f64]| {
        if v.len() > 1 {
            ((v[v.len() - 1] - v[0]) / (v.len() - 1) as f64).abs()
        } else {
            0.0
        }
    };
    let (p_az, p_el) = (
        pitch(&frame.column_azimuth_rad),
        pitch(&frame.row_elevation_rad),
    );
    let footprint_m = mean_range * (p_az * p_el).sqrt();
    let area_m2 = nf * mean_range * mean_range * p_az * p_el;
    let a = (area_m2 / std::f64::consts::PI).sqrt();
    let depth_correction_m = 2.0 * a / 3.0;
    let u = centroid.try_normalize(1e-12).unwrap_or_else(Vector3::z);
    let position_m = centroid + u * depth_correction_m;
    let var_along = mean_sigma2.max(range_var) / nf + depth_correction_m.powi(2);
    let var_lateral = footprint_m * footprint_m / (24.0 * nf.sqrt())
        + mean_sigma2.max(range_var) * p_az * p_el
        + (a / 2.0).powi(2);
    // Orthonormal basis (u, e1, e2).
    let helper = if u.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = u.cross(&helper).normalize();
    let e2 = u.cross(&e1);
    let covariance_m2 =
        u * u.transpose() * var_along + (e1 * e1.transpose() + e2 * e2.transpose()) * var_lateral;
    Ok(CoarseMeasurement {
        position_m,
        covariance_m2,
        visible_centroid_m: centroid,
        depth_correction_m,
        pixels: n,
        extent_m,
        mean_range_m: mean_range,
    })
}

/// Rotation variance [rad²] of a coarse measurement's pose message: "attitude not measured" (the
/// architecture contract; pose_kalman treats ≥ 1e3 as unmeasured).
pub const UNMEASURED_ROTATION_VARIANCE_RAD2: f64 = 1e6;

/// The pose of a coarse measurement as published on `matching/pose`: position the corrected centroid with
/// its covariance, orientation identity, rotation covariance diagonal
/// [`UNMEASURED_ROTATION_VARIANCE_RAD2`], no position–rotation correlation.
pub fn coarse_pose(m: &CoarseMeasurement) -> fts_msgs::geometry_msgs::PoseWithCovariance {
    let mut covariance = [0.0; 36];
    for r in 0..3 {
        for c in 0..3 {
            covariance[r * 6 + c] = m.covariance_m2[(r, c)];
        }
        covariance[(r + 3) * 7] = UNMEASURED_ROTATION_VARIANCE_RAD2;
    }
    fts_msgs::geometry_msgs::PoseWithCovariance {
        pose: fts_msgs::geometry_msgs::Pose::from(nalgebra::Isometry3::from_parts(
            m.position_m.into(),
            nalgebra::UnitQuaternion::identity(),
        )),
        covariance,
    }
}

/// The `matching/match` message of a coarse measurement: `matched = false`, `mode = "centroid"`, the
/// reason (why the models did not match, and what was measured instead) and the centroid pose.
pub fn coarse_match_msg(
    m: &CoarseMeasurement,
    header: fts_msgs::std_msgs::Header,
    no_match_reason: &str,
    processing_time_s: f64,
) -> fts_msgs::msg::ModelMatch {
    fts_msgs::msg::ModelMatch {
        header,
        matched: false,
        reason: format!(
            "no model match ({no_match_reason}); coarse centroid of a {}-pixel blob {:.1} m across at {:.1} m, \
             corrected {:.2} m for the visible surface; attitude not measured",
            m.pixels, m.extent_m, m.mean_range_m, m.depth_correction_m
        ),
        mode: "centroid".into(),
        pose: coarse_pose(m),
        processing_time_s,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn coarse_parameters_are_validated_by_name() {
        assert!(CoarseParams::default().validate().is_ok());
        let p = crate::MatchParams {
            coarse: CoarseParams {
                max_angular_extent_rad: 0.0,
                ..CoarseParams::default()
            },
            ..crate::MatchParams::default()
        };
        let e = p.validate().expect_err("zero angular extent");
        assert_eq!(e.name, "coarse.max_angular_extent_rad");
        let c = CoarseParams {
            min_pixels: 0,
            ..CoarseParams::default()
        };
        assert_eq!(
            c.validate().expect_err("no pixels").name,
            "coarse.min_pixels"
        );
    }

    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A 256×256, 20° scan; a sphere of radius `a` centred at `centre`, range noise `sigma`.
    fn sphere_frame(centre: Vector3<f64>, a: f64, sigma: f64, seed: u64) -> (RangeFrame, Vec<f32>) {
        let n = 256;
        let fov = 20f64.to_radians();
        let angles: Vec<f64> = (0..n)
            .map(|i| -fov / 2.0 + fov * (i as f64 + 0.5) / n as f64)
            .collect();
        let mut frame = RangeFrame {
            width: n,
            height: n,
            column_azimuth_rad: angles.clone(),
            row_elevation_rad: angles.iter().rev().copied().collect(),
            row_reference_from_scanner: Vec::new(),
            range_m: vec![f32::NAN; n * n],
            row_time_offset_s: Vec::new(),
            column_time_offset_s: Vec::new(),
            deskew: None,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma).unwrap();
        for r in 0..n {
            for c in 0..n {
                let d = frame.direction(r, c);
                // Ray–sphere intersection (nearest).
                let b = d.dot(&centre);
                let disc = b * b - (centre.norm_squared() - a * a);
                if disc >= 0.0 {
                    let t = b - disc.sqrt();
                    frame.range_m[r * n + c] = (t + noise.sample(&mut rng)) as f32;
                }
            }
        }
        (frame, vec![sigma as f32; n * n])
    }

    #[test]
    fn sphere_centre_within_the_predicted_sigma() {
        // Two ranges: ~3 pixels (1 km) and ~200 pixels (100 m) across a 1.7 m sphere (a 3 m box's area).
        for (range, seed) in [(1000.0, 1u64), (400.0, 2), (100.0, 3)] {
            let mut worst: f64 = 0.0;
            for k in 0..20 {
                let az = (-5.0 + 0.5 * k as f64).to_radians();
                let el = (3.0 - 0.3 * k as f64).to_radians();
                let d = Vector3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos());
                let centre = d * range;
                let (frame, sig) = sphere_frame(centre, 1.7, 0.3, seed * 100 + k);
                let m = coarse_centroid(&frame, Some(&sig), &CoarseParams::default()).unwrap();
                let e = m.position_m - centre;
                let nees = e.dot(&(m.covariance_m2.try_inverse().unwrap() * e));
                // 3 dof: p = 0.999 bound 16.3 for each of the 60 trials.
                assert!(
                    nees < 16.3,
                    "range {range} k {k}: error {e:?}, NEES {nees}, {m:?}"
                );
                worst = worst.max(nees);
                // Bearing within Table 1's 0.05 deg in single frames at 100 m and 400 m.
                if range <= 400.0 {
                    let bearing_err = m.position_m.angle(&centre).to_degrees();
                    assert!(bearing_err < 0.05, "bearing error {bearing_err} deg");
                }
                assert!(m.depth_correction_m > 0.5 && m.depth_correction_m < 2.5);
            }
            assert!(worst > 0.0);
        }
    }

    #[test]
    fn uncorrected_centroid_is_biased_by_the_visible_surface() {
        let centre = Vector3::new(0.0, 0.0, 100.0);
        let (frame, sig) = sphere_frame(centre, 1.7, 0.01, 9);
        let m = coarse_centroid(&frame, Some(&sig), &CoarseParams::default()).unwrap();
        // The visible points are ~2a/3 = 1.13 m in front of the centre; the correction removes that.
        assert!((centre.z - m.visible_centroid_m.z - 2.0 * 1.7 / 3.0).abs() < 0.1);
        assert!((m.position_m - centre).norm() < 0.1, "{m:?}");
    }

    #[test]
    fn refuses_what_is_not_a_compact_target() {
        let (mut frame, _) = sphere_frame(Vector3::new(0.0, 0.0, 1000.0), 1.7, 0.3, 4);
        // Nothing.
        let empty = RangeFrame {
            range_m: vec![f32::NAN; frame.range_m.len()],
            ..frame.clone()
        };
        assert_eq!(
            coarse_centroid(&empty, None, &CoarseParams::default()),
            Err(CoarseError::NoReturns)
        );
        // A wall filling the image: truncated.
        let wall = RangeFrame {
            range_m: vec![50.0; frame.range_m.len()],
            ..frame.clone()
        };
        assert_eq!(
            coarse_centroid(&wall, None, &CoarseParams::default()),
            Err(CoarseError::Truncated)
        );
        // A large flat object inside the image: not compact.
        let n = frame.width;
        for r in 20..236 {
            for c in 20..236 {
                frame.range_m[r * n + c] = 200.0;
            }
        }
        assert!(matches!(
            coarse_centroid(&frame, None, &CoarseParams::default()),
            Err(CoarseError::NotCompact { .. })
        ));
        assert!(matches!(
            coarse_centroid(&frame, Some(&[0.1; 3]), &CoarseParams::default()),
            Err(CoarseError::SigmaSize { .. })
        ));
    }

    #[test]
    fn pose_message_says_attitude_not_measured() {
        let (frame, sig) = sphere_frame(Vector3::new(10.0, -5.0, 1000.0), 1.7, 0.3, 5);
        let m = coarse_centroid(&frame, Some(&sig), &CoarseParams::default()).unwrap();
        let p = coarse_pose(&m);
        for i in 3..6 {
            assert_eq!(p.covariance[i * 7], UNMEASURED_ROTATION_VARIANCE_RAD2);
            for j in 0..3 {
                assert_eq!(p.covariance[i * 6 + j], 0.0);
            }
        }
        assert_eq!(p.pose.orientation.w, 1.0);
        let mm = coarse_match_msg(&m, Default::default(), "1 surface", 0.0);
        assert!(!mm.matched);
        assert_eq!(mm.mode, "centroid");
        assert!(mm.reason.contains("attitude not measured"));
    }
}
