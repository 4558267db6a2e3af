//! Rotation-group helpers for the multiplicative (error-state) attitude formulation.
//!
//! Attitude errors are rotation vectors (axis × angle, radians) applied on the *left*, in the axes of the
//! reference frame: `scanner_from_target_true = Exp(δθ) * scanner_from_target_estimate`. This is the same
//! convention as the rotation part of a ROS `PoseWithCovariance` covariance (rotation about the fixed x, y, z
//! axes of `header.frame_id`), so measurement covariances are used without re-expression.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Skew-symmetric (cross-product) matrix: `skew(a) * b == a.cross(&b)`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Exponential map of SO(3): the rotation by `|phi|` radians about `phi / |phi|`.
pub fn exp(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*phi)
}

/// Logarithm of SO(3): the rotation vector of `q`, angle in `[0, pi]` (the shorter way round, whatever the
/// sign of the quaternion).
pub fn log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // Pick the hemisphere with w >= 0 so the angle is at most pi.
    let q = if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        *q
    };
    let v = q.imag();
    let s = v.norm();
    if s < 1e-12 {
        // Small angle: log ~ 2 v (first order), exact to O(|v|^3).
        return 2.0 * v;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// Right Jacobian of SO(3): `Exp(phi + d) ~ Exp(phi) * Exp(jr(phi) * d)` for small `d`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let k = skew(phi);
    let k2 = k * k;
    if theta2 < 1e-10 {
        return Matrix3::identity() - 0.5 * k + k2 / 6.0;
    }
    let theta = theta2.sqrt();
    Matrix3::identity() - (1.0 - theta.cos()) / theta2 * k
        + (theta - theta.sin()) / (theta2 * theta) * k2
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn log_inverts_exp_including_negative_w() {
        let phi = Vector3::new(0.3, -1.2, 2.0);
        let q = exp(&phi);
        assert_relative_eq!(log(&q), phi, epsilon = 1e-12);
        let neg = UnitQuaternion::new_unchecked(-q.into_inner());
        assert_relative_eq!(log(&neg), phi, epsilon = 1e-12);
    }

    #[test]
    fn right_jacobian_matches_finite_difference() {
        let phi = Vector3::new(0.7, -0.4, 1.1);
        let jr = right_jacobian(&phi);
        let h = 1e-6;
        for i in 0..3 {
            let mut d = Vector3::zeros();
            d[i] = h;
            // Exp(phi)^-1 Exp(phi + d) = Exp(jr d)
            let lhs = log(&(exp(&phi).inverse() * exp(&(phi + d)))) / h;
            assert_relative_eq!(lhs, jr.column(i).into_owned(), epsilon = 1e-5);
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert_relative_eq!(
            wrap_angle(3.0 * std::f64::consts::PI),
            std::f64::consts::PI,
            epsilon = 1e-12
        );
        assert_relative_eq!(wrap_angle(-0.5), -0.5);
        assert_relative_eq!(
            wrap_angle(7.0),
            7.0 - std::f64::consts::TAU,
            epsilon = 1e-12
        );
    }
}
