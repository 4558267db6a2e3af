//! Synthetic range scans built from the ScanInfo angular model (no scanner_driver dependency):
//! analytic spheres plus, optionally, the robot's own collision shapes (for the self filter).
#![allow(dead_code, clippy::unwrap_used)]

use std::path::Path;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use obstacle_avoidance::{MeshResolver, RangeScan, RobotModel};
use parry3d::query::Ray;
use parry3d::shape::SharedShape;

pub fn telerobot() -> RobotModel {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/fts_telerobot.urdf");
    RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).unwrap()
}

/// An owned range image with its angular model.
pub struct OwnedScan {
    pub width: usize,
    pub height: usize,
    pub range: Vec<f32>,
    pub sigma: Vec<f32>,
    pub az: Vec<f64>,
    pub el: Vec<f64>,
    pub rowq: Vec<UnitQuaternion<f64>>,
    pub stamp: f64,
}

impl OwnedScan {
    pub fn view(&self) -> RangeScan<'_> {
        RangeScan {
            width: self.width,
            height: self.height,
            range_m: &self.range,
            range_sigma_m: Some(&self.sigma),
            column_azimuth_rad: &self.az,
            row_elevation_rad: &self.el,
            row_reference_from_scanner: &self.rowq,
            stamp_s: self.stamp,
        }
    }
}

/// Scene of spheres (centre, radius) in the base frame, and robot shapes placed in the base frame.
pub struct Scene {
    pub spheres: Vec<(Point3<f64>, f64)>,
    pub robot: Vec<(Isometry3<f32>, SharedShape)>,
}

/// Scans the scene from `base_from_optical` (optical frame at the stamp). Row i is measured with the
/// platform yawed by `row_yaw_rad(i)` about the optical y axis relative to the stamp, so its
/// row_reference_from_scanner is that rotation; ranges are exact, sigma constant.
#[allow(clippy::too_many_arguments)]
pub fn scan(
    scene: &Scene,
    base_from_optical: &Isometry3<f64>,
    width: usize,
    height: usize,
    az_half: f64,
    el_half: f64,
    row_yaw_rad: &dyn Fn(usize) -> f64,
    sigma: f32,
    stamp: f64,
) -> OwnedScan {
    let az: Vec<f64> = (0..width)
        .map(|j| -az_half + 2.0 * az_half * (j as f64 + 0.5) / width as f64)
        .collect();
    let el: Vec<f64> = (0..height)
        .map(|i| el_half - 2.0 * el_half * (i as f64 + 0.5) / height as f64)
        .collect();
    let rowq: Vec<UnitQuaternion<f64>> = (0..height)
        .map(|i| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), row_yaw_rad(i)))
        .collect();
    let o = base_from_optical.translation.vector;
    let mut range = vec![f32::NAN; width * height];
    for i in 0..height {
        for j in 0..width {
            let d_meas = Vector3::new(
                el[i].cos() * az[j].sin(),
                -el[i].sin(),
                el[i].cos() * az[j].cos(),
            );
            let d = base_from_optical.rotation * (rowq[i] * d_meas);
            let mut best = f64::INFINITY;
            for (c, r) in &scene.spheres {
                let oc = o - c.coords;
                let b = oc.dot(&d);
                let disc = b * b - (oc.norm_squared() - r * r);
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 && t < best {
                        best = t;
                    }
                }
            }
            let ray = Ray::new(Point3::from(o.cast::<f32>()), d.cast::<f32>());
            for (iso, s) in &scene.robot {
                if let Some(t) = s.cast_ray(iso, &ray, 100.0, true)
                    && f64::from(t) < best
                    && t > 0.0
                {
                    best = f64::from(t);
                }
            }
            if best.is_finite() {
                range[i * width + j] = best as f32;
            }
        }
    }
    OwnedScan {
        width,
        height,
        sigma: vec![sigma; width * height],
        range,
        az,
        el,
        rowq,
        stamp,
    }
}

/// The robot's collision shapes at `poses` (base frame).
pub fn robot_shapes(
    model: &RobotModel,
    poses: &[Isometry3<f64>],
) -> Vec<(Isometry3<f32>, SharedShape)> {
    model
        .links()
        .iter()
        .zip(poses)
        .flat_map(|(l, p)| {
            let p32: Isometry3<f32> = p.cast();
            l.shapes
                .iter()
                .map(move |s| (p32 * s.link_from_shape, s.shape.clone()))
        })
        .collect()
}
