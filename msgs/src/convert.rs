//! Conversions between message geometry and nalgebra types.

use crate::geometry_msgs::{Point, Pose, Quaternion, Transform, Vector3};
use nalgebra as na;

impl From<na::Point3<f64>> for Point {
    fn from(p: na::Point3<f64>) -> Self {
        Point {
            x: p.x,
            y: p.y,
            z: p.z,
        }
    }
}

impl From<Point> for na::Point3<f64> {
    fn from(p: Point) -> Self {
        na::Point3::new(p.x, p.y, p.z)
    }
}

impl From<na::Vector3<f64>> for Vector3 {
    fn from(v: na::Vector3<f64>) -> Self {
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<Vector3> for na::Vector3<f64> {
    fn from(v: Vector3) -> Self {
        na::Vector3::new(v.x, v.y, v.z)
    }
}

impl From<na::UnitQuaternion<f64>> for Quaternion {
    fn from(q: na::UnitQuaternion<f64>) -> Self {
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
}

impl Quaternion {
    /// The rotation, normalised; `None` if the quaternion is not finite or has (near) zero norm.
    pub fn to_unit(&self) -> Option<na::UnitQuaternion<f64>> {
        let q = na::Quaternion::new(self.w, self.x, self.y, self.z);
        let n = q.norm();
        if !n.is_finite() || n < 1e-9 {
            return None;
        }
        Some(na::UnitQuaternion::new_normalize(q))
    }
}

impl From<na::Isometry3<f64>> for Pose {
    fn from(iso: na::Isometry3<f64>) -> Self {
        Pose {
            position: na::Point3::from(iso.translation.vector).into(),
            orientation: iso.rotation.into(),
        }
    }
}

impl Pose {
    /// The pose as an isometry (`frame_from_body`); `None` for a non-finite position or an
    /// invalid quaternion.
    pub fn to_isometry(&self) -> Option<na::Isometry3<f64>> {
        let p = self.position;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return None;
        }
        Some(na::Isometry3::from_parts(
            na::Translation3::new(p.x, p.y, p.z),
            self.orientation.to_unit()?,
        ))
    }
}

impl From<na::Isometry3<f64>> for Transform {
    fn from(iso: na::Isometry3<f64>) -> Self {
        Transform {
            translation: iso.translation.vector.into(),
            rotation: iso.rotation.into(),
        }
    }
}

impl Transform {
    /// The transform as an isometry (`parent_from_child`); `None` if not finite/valid.
    pub fn to_isometry(&self) -> Option<na::Isometry3<f64>> {
        Pose {
            position: Point {
                x: self.translation.x,
                y: self.translation.y,
                z: self.translation.z,
            },
            orientation: self.rotation,
        }
        .to_isometry()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isometry_round_trip() {
        let iso = na::Isometry3::new(
            na::Vector3::new(1.0, -2.0, 3.5),
            na::Vector3::new(0.3, -0.2, 1.1),
        );
        let back = Pose::from(iso).to_isometry().expect("valid");
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }

    #[test]
    fn invalid_quaternions_are_refused() {
        let q = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(q.to_unit().is_none());
        let q = Quaternion {
            x: f64::NAN,
            ..Default::default()
        };
        assert!(q.to_unit().is_none());
    }
}
