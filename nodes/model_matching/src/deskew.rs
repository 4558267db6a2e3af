//! De-skew: undo the target's own motion during the scan.
//!
//! The scanner rasters rows top-down; pixel (i, j) is measured at `stamp + row_time_offset_s[i] +
//! column_time_offset_s[j]` (`msgs/fts_msgs/msg/ScanInfo.msg`). The platform's rotation during the
//! scan is undone per row (`row_reference_from_scanner`), but a target moving relative to the
//! reference frame is seen at a different time in every row: a point of the target measured at time
//! offset `t` is where that point of the body was at `stamp + t`,
//!
//! `p_meas = p_ref + u(p) t`, `u(p) = v + ω × (p − c)`,
//!
//! with `v` the velocity of the target origin `c` relative to the reference frame and `ω` the
//! target's angular velocity relative to it (reference optical axes), to first order in `t` (the
//! scan lasts 0.09 s; the second-order term `½ a t²` and `ω² t²` are below 10⁻⁵ m here). Hence
//! `p_ref = p_meas − u(p_meas) t` (the difference between `u(p_meas)` and `u(p_ref)` is `ω × u t`,
//! second order). Uncorrected, a target closing at `v_l` is tilted by `v_l / (R ω_el)` about the
//! axis perpendicular to the line of sight and the elevation sweep (8.6 mrad on docking_demo's 30 s
//! glideslope), an error common to all points of the frame that no fit averages out.
//!
//! Two consumers are de-skewed:
//! * the raw range points ([`RangeFrame::ray`] with [`RangeFrame::deskew`] set): exact, per pixel,
//!   with the pixel's own time;
//! * the feature-map geometry ([`deskew_scene`]), fitted by the segmentation on skewed points. The
//!   map `f(p) = p − u(p) t(p)` is smooth (t is affine in elevation and azimuth) and nearly affine over
//!   one surface, so each surface is mapped by the affine expansion of `f` at its centroid: planes by
//!   `n' ∝ J⁻ᵀ n`, through `f(centroid)`; cylinder axes by `J a`; vertices point-wise. The second
//!   derivative of `f` over a 1 m surface at 20 m is of order `v t / R` per metre, i.e. the residual
//!   is below 10⁻⁵ rad (tested against a per-pixel de-skew and refit: `tests/deskew.rs`).
//!
//! A point's time is found from its direction (elevation → row time, azimuth → column time, both
//! interpolated linearly in the scan's angle tables). The platform's rotation during the scan, undone
//! by `row_reference_from_scanner`, moves a direction by at most a few mrad, which changes the time by
//! < 1 ms and the correction by < 0.5 mm/s × 1 ms: ignored for the feature map (exact for the pixels).
//!
//! What remains after de-skewing with an estimated motion is `(u_true − u_est)(p) t`: its effect on
//! the pose is [`residual_covariance`], the prediction's velocity covariance through the same
//! Jacobian. Without a prediction (acquisition) the whole motion is unknown; [`residual_covariance`]
//! with a prior on the velocity gives the term for that case.

use crate::scene::{RangeFrame, Scene, SurfaceKind};
use nalgebra::{Isometry3, Matrix3, Matrix6, Point3, Vector3};

/// The target's motion relative to the reference frame at the stamp (from the tracker).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetMotion {
    /// Target origin at the stamp, reference optical frame \[m\] (the point `ω` turns about).
    pub origin_m: Point3<f64>,
    /// Velocity of the target origin relative to the reference frame, reference optical axes \[m/s\].
    pub velocity_m_s: Vector3<f64>,
    /// Angular velocity of the target relative to the reference frame, reference optical axes
    /// \[rad/s\].
    pub angular_velocity_rad_s: Vector3<f64>,
    /// Covariance of the estimate (velocity, angular velocity) \[m²/s², rad²/s²\], 6×6, linear first.
    pub covariance: Matrix6<f64>,
}

impl TargetMotion {
    /// Velocity of the body point at `p` \[m/s\].
    pub fn point_velocity(&self, p: &Point3<f64>) -> Vector3<f64> {
        self.velocity_m_s + self.angular_velocity_rad_s.cross(&(p - self.origin_m))
    }

    /// The point measured at `p`, `t_s` after the stamp, moved back to the stamp.
    pub fn deskew_point(&self, p: &Point3<f64>, t_s: f64) -> Point3<f64> {
        p - self.point_velocity(p) * t_s
    }

    /// The motion relative to a scanner frame that turns at `scanner_rate_rad_s` (reference axes)
    /// made relative to the reference frame (the scanner's axes held at the stamp): a body at rest
    /// relative to the scanner moves at `ω_s × p` in held axes, so `v + ω_s × c` and `ω + ω_s`.
    /// The tracker estimates the motion relative to the scanner; the rows are corrected to held axes.
    pub fn relative_to_reference(&self, scanner_rate_rad_s: &Vector3<f64>) -> Self {
        Self {
            velocity_m_s: self.velocity_m_s + scanner_rate_rad_s.cross(&self.origin_m.coords),
            angular_velocity_rad_s: self.angular_velocity_rad_s + scanner_rate_rad_s,
            ..*self
        }
    }

    /// Whether every component is finite (a non-finite motion is ignored: no de-skew).
    pub fn is_finite(&self) -> bool {
        self.origin_m.iter().all(|x| x.is_finite())
            && self.velocity_m_s.iter().all(|x| x.is_finite())
            && self.angular_velocity_rad_s.iter().all(|x| x.is_finite())
            && self.covariance.iter().all(|x| x.is_finite())
    }
}

/// `y(x)` by linear interpolation in the monotonic table `xs → ys` (either direction), extrapolated
/// linearly beyond its ends. `None` for tables of fewer than two entries or of unequal length.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    let n = xs.len();
    if n < 2 || ys.len() != n {
        return None;
    }
    let rising = xs[n - 1] > xs[0];
    // First index whose x is past `x` in the table's direction.
    let k = xs.partition_point(|&v| if rising { v < x } else { v > x });
    let i = k.clamp(1, n - 1);
    let (x0, x1) = (xs[i - 1], xs[i]);
    if x1 == x0 {
        return Some(ys[i - 1]);
    }
    Some(ys[i - 1] + (ys[i] - ys[i - 1]) * (x - x0) / (x1 - x0))
}

impl RangeFrame {
    /// Whether the frame carries pixel times (both tables present).
    pub fn has_timing(&self) -> bool {
        self.row_time_offset_s.len() == self.height
            && self.column_time_offset_s.len() == self.width
            && self.height > 0
            && self.width > 0
    }

    /// Time of pixel (row, col) after the stamp \[s\] (0 without timing).
    pub fn pixel_time_s(&self, row: usize, col: usize) -> f64 {
        self.row_time_offset_s.get(row).copied().unwrap_or(0.0)
            + self.column_time_offset_s.get(col).copied().unwrap_or(0.0)
    }

    /// Time after the stamp \[s\] at which the scan looked along the direction of `p` (reference
    /// optical frame), interpolated in the angle tables; `None` without timing or for a frame of a
    /// single row or column (no sweep to interpolate).
    pub fn time_at(&self, p: &Point3<f64>) -> Option<f64> {
        if !self.has_timing() {
            return None;
        }
        let el = (-p.y).atan2(p.x.hypot(p.z));
        let az = p.x.atan2(p.z);
        let tr = interpolate(&self.row_elevation_rad, &self.row_time_offset_s, el)?;
        let tc = interpolate(&self.column_azimuth_rad, &self.column_time_offset_s, az)?;
        Some(tr + tc)
    }

    /// The scanner's angular velocity during the scan, in reference axes \[rad/s\]: the mean rate of
    /// the per-row egocentric correction, `log(q_last q_first⁻¹) / (t_last − t_first)` (`R(t) =
    /// reference_from_scanner(t)` turns as `Ṙ = [ω]× R`). Zero for a frame without row corrections (no
    /// platform rotation to undo); `None` without timing or for a single row.
    pub fn scanner_rotation_rate_rad_s(&self) -> Option<Vector3<f64>> {
        if !self.has_timing() || self.height < 2 {
            return None;
        }
        let (Some(first), Some(last)) = (
            self.row_reference_from_scanner.first(),
            self.row_reference_from_scanner.last(),
        ) else {
            return Some(Vector3::zeros());
        };
        let dt = self.row_time_offset_s[self.height - 1] - self.row_time_offset_s[0];
        if dt == 0.0 || !dt.is_finite() {
            return None;
        }
        Some((last * first.inverse()).scaled_axis() / dt)
    }

    /// Elevation swept per second by the row scan \[rad/s\] (> 0), `None` without timing.
    pub fn elevation_scan_rate_rad_s(&self) -> Option<f64> {
        if !self.has_timing() || self.height < 2 {
            return None;
        }
        let h = self.height - 1;
        let dt = self.row_time_offset_s[h] - self.row_time_offset_s[0];
        let de = (self.row_elevation_rad[h] - self.row_elevation_rad[0]).abs();
        (dt.abs() > 0.0 && de > 0.0).then(|| de / dt.abs())
    }
}

/// The de-skew map `f(p) = p − u(p) t(p)` and its Jacobian at `p` (central differences over ±1 cm:
/// `t` is affine in the angles, so the step only has to be small against the range).
fn map_and_jacobian(
    frame: &RangeFrame,
    motion: &TargetMotion,
    p: &Point3<f64>,
) -> Option<(Point3<f64>, Matrix3<f64>)> {
    let f = |q: &Point3<f64>| -> Option<Point3<f64>> {
        Some(motion.deskew_point(q, frame.time_at(q)?))
    };
    let h = 0.01;
    let mut j = Matrix3::zeros();
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = h;
        let d = (f(&(p + e))? - f(&(p - e))?) / (2.0 * h);
        j.set_column(k, &d);
    }
    Some((f(p)?, j))
}

/// The feature map moved to the stamp: every surface by the affine expansion of the de-skew map at
/// its centroid, every vertex point-wise (module doc). Sigmas, areas and topology are unchanged.
/// Returns the scene unchanged when the frame has no timing or the motion is not finite.
pub fn deskew_scene(scene: &Scene, frame: &RangeFrame, motion: &TargetMotion) -> Scene {
    let mut out = scene.clone();
    if !frame.has_timing() || !motion.is_finite() {
        return out;
    }
    for s in &mut out.surfaces {
        let Some((c, j)) = map_and_jacobian(frame, motion, &s.centroid) else {
            continue;
        };
        let Some(jit) = j.try_inverse().map(|m| m.transpose()) else {
            continue;
        };
        let affine = |x: &Point3<f64>| c + j * (x - s.centroid);
        let normal_map = |n: &Vector3<f64>| (jit * n).try_normalize(1e-12).unwrap_or(*n);
        s.kind = match &s.kind {
            SurfaceKind::Plane { normal, .. } => {
                let n = normal_map(normal);
                SurfaceKind::Plane {
                    normal: n,
                    offset_m: n.dot(&c.coords),
                }
            }
            SurfaceKind::Cylinder {
                axis,
                point,
                radius_m,
            } => {
                let a = (j * axis).try_normalize(1e-12).unwrap_or(*axis);
                let q = affine(point);
                // Back to the axis point nearest the (new) centroid.
                let q = q + a * a.dot(&(c - q));
                SurfaceKind::Cylinder {
                    axis: a,
                    point: q,
                    radius_m: *radius_m,
                }
            }
            SurfaceKind::Sphere { center, radius_m } => SurfaceKind::Sphere {
                center: affine(center),
                radius_m: *radius_m,
            },
        };
        s.normal = normal_map(&s.normal);
        s.centroid = c;
    }
    for v in &mut out.vertices {
        if let Some(t) = frame.time_at(&v.position) {
            v.position = motion.deskew_point(&v.position, t);
        }
    }
    out
}

/// Covariance of the pose error (x, y, z, rot x, rot y, rot z; scanner frame, left perturbation)
/// left by a scan-motion error of covariance `motion_covariance` (velocity, angular velocity; the
/// error of the de-skew's motion, or the whole motion when nothing was de-skewed) for a target at
/// `pose` in `frame`.
///
/// With `t_c` the time at which the scan crossed the target origin, the residual displacement field
/// `δu(p) t(p)` moves the target rigidly by `δv t_c`, turns it by `δω t_c`, and shears it: the
/// line-of-sight component `δv_l` moves each row's range by `δv_l Δy / (R ω_el)` for a point `Δy`
/// below the origin, a tilt of `δv_l / (R ω_el)` about `a = los × sweep` (sweep: the elevation
/// sweep direction, optical up projected normal to the line of sight). The in-plane velocity
/// components shear and stretch the surfaces within their planes, which the point-to-plane fit does
/// not see, and `δω × (p − c) t` is quadratic across the target (a bend, no tilt): both are left out.
///
/// Returns zeros without timing, or for a target at the origin or along the elevation sweep axis.
pub fn residual_covariance(
    pose: &Isometry3<f64>,
    frame: &RangeFrame,
    motion_covariance: &Matrix6<f64>,
) -> Matrix6<f64> {
    let c = Point3::from(pose.translation.vector);
    let range_m = c.coords.norm();
    let (Some(t_c), Some(w)) = (frame.time_at(&c), frame.elevation_scan_rate_rad_s()) else {
        return Matrix6::zeros();
    };
    if !(range_m > 0.0 && motion_covariance.iter().all(|x| x.is_finite())) {
        return Matrix6::zeros();
    }
    let los = c.coords / range_m;
    let up = Vector3::new(0.0, -1.0, 0.0);
    let Some(sweep) = (up - los * up.dot(&los)).try_normalize(1e-9) else {
        return Matrix6::zeros();
    };
    let a = los.cross(&sweep);
    let mut g = Matrix6::zeros();
    for i in 0..3 {
        g[(i, i)] = t_c;
        g[(i + 3, i + 3)] = t_c;
    }
    let tilt: Matrix3<f64> = a * los.transpose() / (range_m * w);
    g.fixed_view_mut::<3, 3>(3, 0).copy_from(&tilt);
    let cov = g * motion_covariance * g.transpose();
    (cov + cov.transpose()) * 0.5
}

/// A prior on an unknown scan motion: each velocity component uniform in `±max_speed_m_s` (variance
/// `max²/3`), angular velocity not included (its rigid part `ω t_c` is zero for a target crossed at
/// mid-scan, the rest a bend).
pub fn unknown_motion_covariance(max_speed_m_s: f64) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    let var = max_speed_m_s * max_speed_m_s / 3.0;
    for i in 0..3 {
        m[(i, i)] = var;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// A frame whose row corrections turn at a constant rate gives back that rate (the sign law
    /// `Ṙ = [ω]× R`: a scanner-fixed vector `R(t) s` moves at `ω × R s`), and zero without rows.
    #[test]
    fn scanner_rate_from_row_corrections() {
        let w = Vector3::new(2e-3, -1.1e-3, 0.7e-3);
        let (height, width) = (40, 3);
        let times: Vec<f64> = (0..height)
            .map(|i| -0.045 + 0.09 * i as f64 / 39.0)
            .collect();
        let mut frame = RangeFrame {
            width,
            height,
            column_azimuth_rad: vec![-0.01, 0.0, 0.01],
            row_elevation_rad: (0..height).map(|i| 0.02 - 0.001 * i as f64).collect(),
            row_reference_from_scanner: times
                .iter()
                .map(|t| UnitQuaternion::from_scaled_axis(w * *t))
                .collect(),
            range_m: vec![10.0; width * height],
            row_time_offset_s: times.clone(),
            column_time_offset_s: vec![0.0, 1e-4, 2e-4],
            deskew: None,
        };
        let got = frame
            .scanner_rotation_rate_rad_s()
            .unwrap_or_else(Vector3::zeros);
        assert!((got - w).norm() < 1e-12 * w.norm().max(1.0), "{got} vs {w}");
        // The vector check of the sign: a scanner-fixed direction in reference axes moves at ω × d.
        let s = Vector3::new(0.3, -0.2, 1.0);
        let (r0, r1) = (
            frame.row_reference_from_scanner[0],
            frame.row_reference_from_scanner[39],
        );
        let rate = (r1 * s - r0 * s) / (times[39] - times[0]);
        assert!(
            (rate - got.cross(&(r0 * s))).norm() < 1e-6,
            "{rate} vs {}",
            got.cross(&(r0 * s))
        );
        frame.row_reference_from_scanner.clear();
        assert_eq!(frame.scanner_rotation_rate_rad_s(), Some(Vector3::zeros()));
        frame.row_time_offset_s.clear();
        assert_eq!(frame.scanner_rotation_rate_rad_s(), None);
    }

    /// A body at rest relative to a turning scanner moves, in held axes, like a rigid rotation about
    /// the scanner at its rate: every point's velocity `ω_s × p`.
    #[test]
    fn rest_relative_to_turning_scanner_is_rotation_about_the_scanner() {
        let ws = Vector3::new(1e-3, 2e-3, -3e-3);
        let still = TargetMotion {
            origin_m: Point3::new(0.5, -1.0, 20.0),
            velocity_m_s: Vector3::zeros(),
            angular_velocity_rad_s: Vector3::zeros(),
            covariance: Matrix6::identity(),
        };
        let m = still.relative_to_reference(&ws);
        for p in [Point3::new(0.0, 0.0, 19.0), Point3::new(1.0, 2.0, 21.0)] {
            assert!((m.point_velocity(&p) - ws.cross(&p.coords)).norm() < 1e-15);
        }
        assert_eq!(m.covariance, still.covariance);
    }

    #[test]
    fn interpolation_is_exact_on_affine_tables_in_both_directions() {
        let xs: Vec<f64> = (0..5).map(|i| 0.2 - 0.1 * i as f64).collect();
        let ys: Vec<f64> = xs.iter().map(|x| 3.0 * x + 1.0).collect();
        for x in [-0.5, -0.15, 0.0, 0.07, 0.2, 0.9] {
            let y = interpolate(&xs, &ys, x).unwrap_or(f64::NAN);
            assert!((y - (3.0 * x + 1.0)).abs() < 1e-12, "{x}: {y}");
        }
        let rev: Vec<f64> = xs.iter().rev().copied().collect();
        let yr: Vec<f64> = ys.iter().rev().copied().collect();
        assert!((interpolate(&rev, &yr, 0.05).unwrap_or(f64::NAN) - 1.15).abs() < 1e-12);
        assert!(interpolate(&xs[..1], &ys[..1], 0.0).is_none());
    }
}
