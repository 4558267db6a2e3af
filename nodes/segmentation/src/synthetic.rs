//! Synthetic range frames with exactly known geometry, for tests and benchmarks: a small ray
//! caster of parallelograms, boxes, finite cylinders, spheres, paraboloid dishes and cone
//! frusta, a raster-scan camera with the
//! angular model of ScanInfo, per-row platform rotation during the scan, and Gaussian range
//! noise drawn from a caller-supplied RNG. The scanner_driver crate is the full simulator; this
//! one exists so the segmentation can be tested against closed-form scenes on its own.

use crate::frame::{RangeFrame, Stamp};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::BTreeMap;

/// A primitive of a synthetic scene; ids are ground-truth labels (non-zero).
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// Parallelogram `corner + a u + b v`, a, b in [0, 1]; `u` and `v` orthogonal.
    Quad {
        /// Corner [m].
        corner: Vector3<f64>,
        /// First side [m].
        u: Vector3<f64>,
        /// Second side [m], orthogonal to `u`.
        v: Vector3<f64>,
        /// Label.
        id: u16,
    },
    /// Finite open cylinder from `base` along unit `axis` for `length_m`.
    Cylinder {
        /// Centre of the base circle [m].
        base: Vector3<f64>,
        /// Unit axis.
        axis: Vector3<f64>,
        /// Radius [m].
        radius_m: f64,
        /// Length [m].
        length_m: f64,
        /// Label.
        id: u16,
    },
    /// Sphere.
    Sphere {
        /// Centre [m].
        center: Vector3<f64>,
        /// Radius [m].
        radius_m: f64,
        /// Label.
        id: u16,
    },
    /// Paraboloid dish (a reflector antenna): points `vertex + w` with
    /// `w . axis = |w_perp|^2 / (4 focal_length_m)` and `|w_perp| <= rim_radius_m`; `axis` is
    /// unit and points from the vertex into the dish (its concave side, towards the focus).
    Paraboloid {
        /// Vertex [m].
        vertex: Vector3<f64>,
        /// Unit axis, vertex towards focus.
        axis: Vector3<f64>,
        /// Focal length [m].
        focal_length_m: f64,
        /// Rim radius [m].
        rim_radius_m: f64,
        /// Label.
        id: u16,
    },
    /// Cone frustum (a nozzle, a conical adapter): points `apex + w` with
    /// `w . axis = |w| cos(half_angle_rad)` at axial distances `near_m..=far_m` from the apex.
    Cone {
        /// Apex [m].
        apex: Vector3<f64>,
        /// Unit axis, from the apex into the cone.
        axis: Vector3<f64>,
        /// Half opening angle [rad].
        half_angle_rad: f64,
        /// Nearest axial distance from the apex [m].
        near_m: f64,
        /// Farthest axial distance from the apex [m].
        far_m: f64,
        /// Label.
        id: u16,
    },
}

/// The real roots of a t^2 + b t + c = 0 in increasing order (a linear equation when `a`
/// vanishes); NaN for a missing root.
fn quadratic_roots(a: f64, b: f64, c: f64) -> [f64; 2] {
    if a.abs() < 1e-12 {
        return if b.abs() < 1e-15 {
            [f64::NAN; 2]
        } else {
            [-c / b, f64::NAN]
        };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return [f64::NAN; 2];
    }
    // The numerically stable pair.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (t1, t2) = (q / a, if q != 0.0 { c / q } else { -b / a });
    [t1.min(t2), t1.max(t2)]
}

/// A scene in the reference (optical) frame at mid-scan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// Primitives.
    pub primitives: Vec<Primitive>,
}

/// Raster-scan camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Width [px].
    pub width: usize,
    /// Height [px].
    pub height: usize,
    /// Full horizontal field of view [rad].
    pub fov_az_rad: f64,
    /// Full vertical field of view [rad].
    pub fov_el_rad: f64,
    /// Range sigma at 0 m [m].
    pub sigma0_m: f64,
    /// Range sigma growth with range squared [m / m^2].
    pub sigma_per_m2: f64,
    /// Scan duration (rows evenly spread over it) [s].
    pub scan_duration_s: f64,
    /// Platform angular velocity during the scan, in the optical frame [rad/s].
    pub platform_rate_rad_s: Vector3<f64>,
    /// Farthest return [m].
    pub max_range_m: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            width: 128,
            height: 128,
            fov_az_rad: 40f64.to_radians(),
            fov_el_rad: 40f64.to_radians(),
            sigma0_m: 0.002,
            sigma_per_m2: 0.0001,
            scan_duration_s: 0.1,
            platform_rate_rad_s: Vector3::zeros(),
            max_range_m: 100.0,
        }
    }
}

/// A rendered frame with its ground truth.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The frame as the segmentation receives it.
    pub frame: RangeFrame,
    /// Ground-truth label of every pixel (0 = no return).
    pub labels: Vec<u16>,
    /// True outward unit normal of every planar primitive, by label.
    pub plane_normals: BTreeMap<u16, Vector3<f64>>,
}

fn hit(p: &Primitive, d: &Vector3<f64>) -> Option<f64> {
    match p {
        Primitive::Quad { corner, u, v, .. } => {
            let n = u.cross(v);
            let den = n.dot(d);
            if den.abs() < 1e-12 {
                return None;
            }
            let t = n.dot(corner) / den;
            if t <= 0.0 {
                return None;
            }
            let q = d * t - corner;
            let (a, b) = (q.dot(u) / u.norm_squared(), q.dot(v) / v.norm_squared());
            ((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)).then_some(t)
        }
        Primitive::Cylinder {
            base,
            axis,
            radius_m,
            length_m,
            ..
        } => {
            let dp = d - axis * d.dot(axis);
            let op = -base - axis * (-base).dot(axis);
            let (a, b, c) = (
                dp.norm_squared(),
                2.0 * dp.dot(&op),
                op.norm_squared() - radius_m * radius_m,
            );
            let disc = b * b - 4.0 * a * c;
            if a < 1e-15 || disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            [(-b - s) / (2.0 * a), (-b + s) / (2.0 * a)]
                .into_iter()
                .find(|&t| {
                    let h = (d * t - base).dot(axis);
                    t > 0.0 && (0.0..=*length_m).contains(&h)
                })
        }
        Primitive::Sphere {
            center, radius_m, ..
        } => {
            let b = -2.0 * d.dot(center);
            let c = center.norm_squared() - radius_m * radius_m;
            let disc = b * b - 4.0 * c;
            if disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            [(-b - s) / 2.0, (-b + s) / 2.0]
                .into_iter()
                .find(|&t| t > 0.0)
        }
        Primitive::Paraboloid {
            vertex,
            axis,
            focal_length_m: f,
            rim_radius_m,
            ..
        } => {
            // w = t d - vertex: |w|^2 - (w.a)^2 - 4 f (w.a) = 0, with 0 <= w.a <= rim^2 / 4f.
            let (da, va, dv) = (d.dot(axis), vertex.dot(axis), d.dot(vertex));
            let roots = quadratic_roots(
                1.0 - da * da,
                -2.0 * dv + 2.0 * da * va - 4.0 * f * da,
                vertex.norm_squared() - va * va + 4.0 * f * va,
            );
            let h_max = rim_radius_m * rim_radius_m / (4.0 * f);
            roots.into_iter().find(|&t| {
                let h = t * da - va;
                t > 0.0 && (0.0..=h_max).contains(&h)
            })
        }
        Primitive::Cone {
            apex,
            axis,
            half_angle_rad,
            near_m,
            far_m,
            ..
        } => {
            // w = t d - apex: (w.a)^2 - cos^2 |w|^2 = 0 on the nappe w.a > 0.
            let c2 = half_angle_rad.cos().powi(2);
            let (da, va, dv) = (d.dot(axis), apex.dot(axis), d.dot(apex));
            let roots = quadratic_roots(
                da * da - c2,
                -2.0 * da * va + 2.0 * c2 * dv,
                va * va - c2 * apex.norm_squared(),
            );
            roots.into_iter().find(|&t| {
                let h = t * da - va;
                t > 0.0 && (*near_m..=*far_m).contains(&h)
            })
        }
    }
}

fn id_of(p: &Primitive) -> u16 {
    match p {
        Primitive::Quad { id, .. }
        | Primitive::Cylinder { id, .. }
        | Primitive::Sphere { id, .. }
        | Primitive::Paraboloid { id, .. }
        | Primitive::Cone { id, .. } => *id,
    }
}

impl Scene {
    /// Nearest hit along unit ray `d` from the origin: (range, label).
    pub fn cast(&self, d: &Vector3<f64>) -> Option<(f64, u16)> {
        self.primitives
            .iter()
            .filter_map(|p| hit(p, d).map(|t| (t, id_of(p))))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Adds the six faces of a box (ids `first_id..first_id+6`).
    pub fn add_box(
        &mut self,
        center: Vector3<f64>,
        half: Vector3<f64>,
        rotation: Rotation3<f64>,
        first_id: u16,
    ) {
        let ax = [
            rotation * Vector3::x(),
            rotation * Vector3::y(),
            rotation * Vector3::z(),
        ];
        let mut id = first_id;
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            for s in [-1.0, 1.0] {
                let c = center + ax[k] * (s * half[k]) - ax[a] * half[a] - ax[b] * half[b];
                self.primitives.push(Primitive::Quad {
                    corner: c,
                    u: ax[a] * (2.0 * half[a]),
                    v: ax[b] * (2.0 * half[b]),
                    id,
                });
                id += 1;
            }
        }
    }

    /// A wall 6 m away with a rotated 1.2 m box 1.5 m in front of it (three box faces visible).
    pub fn box_on_wall() -> Self {
        let mut s = Scene::default();
        s.primitives.push(Primitive::Quad {
            corner: Vector3::new(-4.0, -4.0, 6.0),
            u: Vector3::new(8.0, 0.0, 0.0),
            v: Vector3::new(0.0, 8.0, 0.0),
            id: 1,
        });
        let rot = Rotation3::from_euler_angles(0.5, 0.6, 0.2);
        s.add_box(
            Vector3::new(0.0, 0.0, 4.5),
            Vector3::new(0.6, 0.6, 0.6),
            rot,
            10,
        );
        s
    }
}

/// `frame` with its returns kept only at the pixels (row, column) where `keep` holds: the
/// others get no return (NaN range), as where a scene holds nothing.
pub fn without_returns_outside(
    mut frame: RangeFrame,
    keep: impl Fn(usize, usize) -> bool,
) -> RangeFrame {
    let w = frame.width;
    for (k, r) in frame.range_m.iter_mut().enumerate() {
        if !keep(k / w, k % w) {
            *r = f32::NAN;
        }
    }
    frame
}

/// Renders `scene` with `camera`; noise from `rng`.
#[allow(clippy::needless_range_loop)]
pub fn render(scene: &Scene, camera: &Camera, rng: &mut impl Rng) -> Rendered {
    let (w, h) = (camera.width, camera.height);
    let az: Vec<f64> = (0..w)
        .map(|j| ((j as f64 + 0.5) / w as f64 - 0.5) * camera.fov_az_rad)
        .collect();
    let el: Vec<f64> = (0..h)
        .map(|i| (0.5 - (i as f64 + 0.5) / h as f64) * camera.fov_el_rad)
        .collect();
    let row_t: Vec<f64> = (0..h)
        .map(|i| ((i as f64 + 0.5) / h as f64 - 0.5) * camera.scan_duration_s)
        .collect();
    let rots: Vec<UnitQuaternion<f64>> = row_t
        .iter()
        .map(|&t| UnitQuaternion::from_scaled_axis(camera.platform_rate_rad_s * t))
        .collect();
    let n = w * h;
    let mut range = vec![f32::NAN; n];
    let mut sigma = vec![f32::NAN; n];
    let mut refl = vec![0.0f32; n];
    let mut labels = vec![0u16; n];
    for i in 0..h {
        let (se, ce) = el[i].sin_cos();
        for j in 0..w {
            let (sa, ca) = az[j].sin_cos();
            let d = rots[i] * Vector3::new(ce * sa, -se, ce * ca);
            let p = i * w + j;
            if let Some((t, id)) = scene.cast(&d)
                && t <= camera.max_range_m
            {
                let s = camera.sigma0_m + camera.sigma_per_m2 * t * t;
                let e: f64 = StandardNormal.sample(rng);
                range[p] = (t + s * e) as f32;
                sigma[p] = s as f32;
                refl[p] = 0.3 + 0.05 * (id % 8) as f32;
                labels[p] = id;
            }
        }
    }
    let mut plane_normals = BTreeMap::new();
    for p in &scene.primitives {
        if let Primitive::Quad { corner, u, v, id } = p {
            let mut nrm = u.cross(v).normalize();
            if nrm.dot(corner) > 0.0 {
                nrm = -nrm;
            }
            plane_normals.insert(*id, nrm);
        }
    }
    let frame = RangeFrame {
        width: w,
        height: h,
        range_m: range,
        range_sigma_m: sigma,
        reflectance: refl,
        column_azimuth_rad: az,
        row_elevation_rad: el,
        row_reference_from_scanner: rots,
        stamp: Stamp {
            sec: 100,
            nanosec: 0,
        },
        frame_id: "scanner_optical_frame".into(),
    };
    Rendered {
        frame,
        labels,
        plane_normals,
    }
}
