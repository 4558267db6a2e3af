//! The paper's three-point pose construction (ERIM 1988, section 2, figure 2).
//!
//! Given three non-colinear feature points measured from the sensor, `R1, R2, R3`, the paper builds the
//! triad
//!
//! ```text
//! U = (R3 - R2) / |R3 - R2|,   V = (R1 - R3) / |R1 - R3|,   W = U x V,   D = [Uᵀ; Vᵀ; Wᵀ]
//! ```
//!
//! `U` and `V` are not orthogonal in general (they are only for a right angle at `P3`), so `D` is not a
//! rotation. We orthonormalise it by the **polar decomposition** (the rotation nearest to `D` in the
//! Frobenius norm, computed by SVD) after normalising `W` to unit length. The polar factor treats `U` and
//! `V` symmetrically (Gram–Schmidt would trust `U` and bend `V`), and it is rotation-equivariant:
//! `polar(D·Qᵀ) = polar(D)·Qᵀ`, so building the same triad from the model points `P1, P2, P3` (body
//! frame) and from the measured points gives the exact attitude in the noise-free case:
//!
//! ```text
//! scanner_from_target.rotation = D_scene⁻¹ · D_model = D_sceneᵀ · D_model
//! scanner_from_target.translation = mean(R) - rotation · mean(P)
//! ```
//!
//! Points that are coincident or nearly colinear (`|U x V| = sin(angle at P3)` below a threshold) are
//! rejected with [`ThreePointError`]: the attitude about the line through them is then undetermined.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Why three points cannot define a triad.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ThreePointError {
    /// A coordinate is NaN or infinite.
    #[error("three-point construction: point {index} is not finite")]
    NotFinite {
        /// 1-based index of the offending point (P1, P2, P3).
        index: usize,
    },
    /// Two of the points coincide (distance below `min_separation_m`).
    #[error(
        "three-point construction: points {a} and {b} are {distance_m:.3e} m apart \
         (need at least {min_separation_m:.3e} m); pick feature points further apart"
    )]
    Coincident {
        /// 1-based index of the first point.
        a: usize,
        /// 1-based index of the second point.
        b: usize,
        /// Their distance [m].
        distance_m: f64,
        /// Required separation [m].
        min_separation_m: f64,
    },
    /// The points are (nearly) colinear: `|U x V|` below `sin(min_angle)`.
    #[error(
        "three-point construction: points are nearly colinear (angle between U and V {angle_rad:.3e} rad, \
         need at least {min_angle_rad:.3e} rad); pick three points that span a triangle"
    )]
    NearlyColinear {
        /// Angle between `U` and `V` folded into [0, pi/2] [rad].
        angle_rad: f64,
        /// Required angle [rad].
        min_angle_rad: f64,
    },
}

/// Limits of the three-point construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThreePointLimits {
    /// Minimum distance between any two points [m].
    pub min_separation_m: f64,
    /// Minimum angle between `U` and `V` (and between `-U` and `V`) [rad].
    pub min_angle_rad: f64,
}

impl Default for ThreePointLimits {
    fn default() -> Self {
        Self {
            min_separation_m: 1e-3,
            min_angle_rad: 1f64.to_radians(),
        }
    }
}

/// The raw (non-orthogonal) direction cosine matrix `D = [Uᵀ; Vᵀ; Wᵀ]` of the paper, `W = U x V` not
/// normalised, exactly as written in section 2.
///
/// # Errors
/// [`ThreePointError`] when the points are not finite, coincide or are nearly colinear.
pub fn paper_direction_cosines(
    r: [Point3<f64>; 3],
    limits: &ThreePointLimits,
) -> Result<Matrix3<f64>, ThreePointError> {
    let (u, v) = triad_uv(r, limits)?;
    let w = u.cross(&v);
    Ok(Matrix3::from_rows(&[
        u.transpose(),
        v.transpose(),
        w.transpose(),
    ]))
}

/// The orthonormalised direction cosine matrix: the rotation nearest to `[Uᵀ; Vᵀ; (W/|W|)ᵀ]`.
///
/// Its rows are the triad's axes expressed in the frame the points are given in, so it maps vectors
/// from that frame into the triad frame.
///
/// # Errors
/// [`ThreePointError`] when the points are not finite, coincide or are nearly colinear.
pub fn direction_cosines(
    r: [Point3<f64>; 3],
    limits: &ThreePointLimits,
) -> Result<Rotation3<f64>, ThreePointError> {
    let (u, v) = triad_uv(r, limits)?;
    let w = u.cross(&v).normalize();
    let d = Matrix3::from_rows(&[u.transpose(), v.transpose(), w.transpose()]);
    Ok(nearest_rotation(&d))
}

/// `scanner_from_target` from three model points `p` (target body frame) and their measurements `r`
/// (scanner frame), by the paper's construction applied to both triples.
///
/// # Errors
/// [`ThreePointError`] when either triple is degenerate.
///
/// # Example
/// ```
/// use model_matching::three_point::{pose_from_three_points, ThreePointLimits};
/// use nalgebra::{Isometry3, Point3, Vector3};
/// let truth = Isometry3::new(Vector3::new(1.0, -2.0, 30.0), Vector3::new(0.3, -1.2, 2.0));
/// let p = [Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0), Point3::new(0.0, 0.0, 1.5)];
/// let r = p.map(|q| truth * q);
/// let est = pose_from_three_points(p, r, &ThreePointLimits::default()).unwrap();
/// assert!((est.translation.vector - truth.translation.vector).norm() < 1e-9);
/// assert!(est.rotation.angle_to(&truth.rotation) < 1e-9);
/// ```
pub fn pose_from_three_points(
    p: [Point3<f64>; 3],
    r: [Point3<f64>; 3],
    limits: &ThreePointLimits,
) -> Result<Isometry3<f64>, ThreePointError> {
    let d_model = direction_cosines(p, limits)?;
    let d_scene = direction_cosines(r, limits)?;
    let rotation = d_scene.inverse() * d_model;
    let mean = |q: &[Point3<f64>; 3]| (q[0].coords + q[1].coords + q[2].coords) / 3.0;
    let t = mean(&r) - rotation * mean(&p);
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// The rotation nearest to `m` in the Frobenius norm (polar factor by SVD, with the determinant fixed to
/// +1).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let mut correction = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        correction[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * correction * v_t)
}

fn triad_uv(
    r: [Point3<f64>; 3],
    limits: &ThreePointLimits,
) -> Result<(Vector3<f64>, Vector3<f64>), ThreePointError> {
    for (i, q) in r.iter().enumerate() {
        if !q.coords.iter().all(|c| c.is_finite()) {
            return Err(ThreePointError::NotFinite { index: i + 1 });
        }
    }
    for (a, b) in [(1usize, 2usize), (2, 3), (1, 3)] {
        let distance_m = (r[a - 1] - r[b - 1]).norm();
        if distance_m < limits.min_separation_m {
            return Err(ThreePointError::Coincident {
                a,
                b,
                distance_m,
                min_separation_m: limits.min_separation_m,
            });
        }
    }
    let u = (r[2] - r[1]).normalize();
    let v = (r[0] - r[2]).normalize();
    let sin = u.cross(&v).norm();
    let angle_rad = sin.clamp(0.0, 1.0).asin();
    if angle_rad < limits.min_angle_rad {
        return Err(ThreePointError::NearlyColinear {
            angle_rad,
            min_angle_rad: limits.min_angle_rad,
        });
    }
    Ok((u, v))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// P2 at the origin, P3 on +x, P1 at P3 + y: U = x, V = y, W = z, so the model triad is the body
    /// frame itself and D of the measured points is the transposed attitude (the paper's direction
    /// cosines: rows are the body axes in scanner coordinates).
    fn right_angle_triple() -> [Point3<f64>; 3] {
        [
            Point3::new(2.0, 1.5, 0.0),
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ]
    }

    #[test]
    fn right_angle_gives_the_direction_cosines_of_the_body_axes() {
        let rot = Rotation3::from_euler_angles(0.4, -0.7, 2.5);
        let pose = Isometry3::from_parts(Translation3::new(0.5, -1.0, 12.0), rot.into());
        let r = right_angle_triple().map(|p| pose * p);
        let d = paper_direction_cosines(r, &ThreePointLimits::default()).unwrap();
        // Already orthonormal: the raw D is the rotation matrix transposed, exactly.
        assert_relative_eq!(d, rot.matrix().transpose(), epsilon = 1e-12);
        let d_ortho = direction_cosines(r, &ThreePointLimits::default()).unwrap();
        assert_relative_eq!(d_ortho.matrix(), &rot.matrix().transpose(), epsilon = 1e-12);
    }

    #[test]
    fn scanner_axes_triple_is_identity() {
        // R2 = 0, R3 = x, R1 = x + y: U = x, V = y, W = z, D = I.
        let r = [
            Point3::new(1.0, 1.0, 0.0),
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
        ];
        let d = paper_direction_cosines(r, &ThreePointLimits::default()).unwrap();
        assert_relative_eq!(d, Matrix3::identity(), epsilon = 1e-15);
    }

    #[test]
    fn oblique_triple_has_unit_u_v_and_w_of_length_sine() {
        // 60 degrees at P3: U = x, V = (cos 120°, sin 120°, 0) pointing from R3 to R1.
        let r = [
            Point3::new(1.0 - 0.5, 3f64.sqrt() / 2.0, 0.0),
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
        ];
        let d = paper_direction_cosines(r, &ThreePointLimits::default()).unwrap();
        assert_relative_eq!(d.row(0).norm(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(d.row(1).norm(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(
            d.row(2).norm(),
            (120f64).to_radians().sin(),
            epsilon = 1e-12
        );
        // Orthonormalised: symmetric about the bisector of U and V, W along +z.
        let o = direction_cosines(r, &ThreePointLimits::default()).unwrap();
        assert_relative_eq!(o.matrix().row(2).transpose(), Vector3::z(), epsilon = 1e-12);
        assert_relative_eq!(
            (o.matrix() * o.matrix().transpose()),
            Matrix3::identity(),
            epsilon = 1e-12
        );
        let u = Vector3::new(d[(0, 0)], d[(0, 1)], d[(0, 2)]);
        let v = Vector3::new(d[(1, 0)], d[(1, 1)], d[(1, 2)]);
        let u_o = o.matrix().row(0).transpose();
        let v_o = o.matrix().row(1).transpose();
        // Polar factor bends U and V by the same angle towards orthogonality.
        assert_relative_eq!(u.angle(&u_o), v.angle(&v_o), epsilon = 1e-12);
        assert_relative_eq!(
            u_o.angle(&v_o),
            std::f64::consts::FRAC_PI_2,
            epsilon = 1e-12
        );
    }

    #[test]
    fn colinear_and_nearly_colinear_points_are_rejected() {
        let limits = ThreePointLimits::default();
        let r = [
            Point3::new(2.0, 0.0, 10.0),
            Point3::new(0.0, 0.0, 10.0),
            Point3::new(1.0, 0.0, 10.0),
        ];
        assert!(matches!(
            pose_from_three_points(r, r, &limits),
            Err(ThreePointError::NearlyColinear { .. })
        ));
        // 0.5 degree off the line: below the default 1 degree.
        let off = 0.5f64.to_radians();
        let r = [
            Point3::new(1.0 - off.cos(), off.sin(), 0.0),
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
        ];
        let err = direction_cosines(r, &limits).unwrap_err();
        match err {
            ThreePointError::NearlyColinear { angle_rad, .. } => {
                assert_relative_eq!(angle_rad, off, epsilon = 1e-9)
            }
            e => panic!("unexpected {e}"),
        }
        // 2 degrees is accepted.
        let on = 2f64.to_radians();
        let r = [
            Point3::new(1.0 - on.cos(), on.sin(), 0.0),
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
        ];
        assert!(direction_cosines(r, &limits).is_ok());
        let msg = ThreePointError::NearlyColinear {
            angle_rad: 0.001,
            min_angle_rad: 0.017,
        }
        .to_string();
        assert!(msg.contains("colinear"), "{msg}");
    }

    #[test]
    fn coincident_and_non_finite_points_are_rejected() {
        let limits = ThreePointLimits::default();
        let r = [
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        assert!(matches!(
            direction_cosines(r, &limits),
            Err(ThreePointError::Coincident { a: 1, b: 2, .. })
        ));
        let r = [
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        assert_eq!(
            direction_cosines(r, &limits),
            Err(ThreePointError::NotFinite { index: 1 })
        );
    }

    #[test]
    fn nearest_rotation_of_a_reflection_is_a_proper_rotation() {
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let r = nearest_rotation(&m);
        assert_relative_eq!(r.matrix().determinant(), 1.0, epsilon = 1e-12);
    }

    proptest! {
        /// Law: the construction recovers any rigid motion exactly from any non-degenerate triple.
        #[test]
        fn recovers_any_pose(
            rx in -3.1f64..3.1, ry in -3.1f64..3.1, rz in -3.1f64..3.1,
            tx in -50.0f64..50.0, ty in -50.0f64..50.0, tz in 1.0f64..120.0,
            a in prop::array::uniform3(-2.0f64..2.0), b in prop::array::uniform3(-2.0f64..2.0),
            c in prop::array::uniform3(-2.0f64..2.0),
        ) {
            let p = [Point3::from(a), Point3::from(b), Point3::from(c)];
            let limits = ThreePointLimits { min_separation_m: 0.1, min_angle_rad: 5f64.to_radians() };
            prop_assume!(direction_cosines(p, &limits).is_ok());
            let truth = Isometry3::new(Vector3::new(tx, ty, tz), Vector3::new(rx, ry, rz));
            let r = p.map(|q| truth * q);
            let est = pose_from_three_points(p, r, &limits).unwrap();
            prop_assert!(est.rotation.angle_to(&truth.rotation) < 1e-8);
            prop_assert!((est.translation.vector - truth.translation.vector).norm() < 1e-8);
        }

        /// Law: the orthonormalised D is always a proper rotation.
        #[test]
        fn orthonormalised_is_rotation(
            a in prop::array::uniform3(-2.0f64..2.0), b in prop::array::uniform3(-2.0f64..2.0),
            c in prop::array::uniform3(-2.0f64..2.0),
        ) {
            let p = [Point3::from(a), Point3::from(b), Point3::from(c)];
            if let Ok(d) = direction_cosines(p, &ThreePointLimits::default()) {
                let m = d.matrix();
                prop_assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-9);
                prop_assert!((m.determinant() - 1.0).abs() < 1e-9);
            }
        }
    }
}
