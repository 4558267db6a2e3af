//! Ideal synthetic frames of a model at a known pose, for tests, benchmarks and the Monte-Carlo
//! evaluation when the full scanner simulator and segmentation are not wanted: a ray-cast range frame
//! with Gaussian range noise, and the feature map an ideal segmentation would produce from it (regions
//! from the truth face labels; planes fitted to the noisy points by principal components, with the
//! fit's covariance; cylinders and spheres from the truth perturbed by their fit's expected error;
//! adjacency and roof/step edges from neighbouring labels).

use crate::model::{MatchModel, ModelFaceKind};
use crate::scene::RangeFrame;
use fts_models::Convexity;
use fts_msgs::geometry_msgs::{Point, Vector3 as MsgVector3};
use fts_msgs::msg::{Edge, FeatureMap, Surface};
use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};
use parry3d::query::Ray;
use parry3d::shape::CompositeShapeRef;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::BTreeMap;

/// A simple raster scanner: square pixel grid, range noise `sigma = range_sigma_m + range_sigma_per_m · r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticScanner {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Full azimuth field of view [rad].
    pub fov_az_rad: f64,
    /// Full elevation field of view [rad].
    pub fov_el_rad: f64,
    /// Constant part of the 1-sigma range noise [m].
    pub range_sigma_m: f64,
    /// Range-proportional part of the 1-sigma range noise [-].
    pub range_sigma_per_m: f64,
    /// Minimum pixels of a region reported as a surface.
    pub min_region_pixels: usize,
}

impl Default for SyntheticScanner {
    fn default() -> Self {
        Self {
            width: 256,
            height: 256,
            fov_az_rad: 20f64.to_radians(),
            fov_el_rad: 20f64.to_radians(),
            range_sigma_m: 0.005,
            range_sigma_per_m: 0.0002,
            min_region_pixels: 12,
        }
    }
}

/// A rendered frame with truth labels (`face_id`, 0 = no return).
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticFrame {
    /// Range frame.
    pub range: RangeFrame,
    /// Face id per pixel.
    pub labels: Vec<u16>,
}

impl SyntheticScanner {
    /// An empty frame with this scanner's angles.
    pub fn empty_frame(&self) -> RangeFrame {
        let az = (0..self.width)
            .map(|j| {
                -self.fov_az_rad / 2.0 + (j as f64 + 0.5) * self.fov_az_rad / self.width as f64
            })
            .collect();
        let el = (0..self.height)
            .map(|i| {
                self.fov_el_rad / 2.0 - (i as f64 + 0.5) * self.fov_el_rad / self.height as f64
            })
            .collect();
        RangeFrame {
            width: self.width,
            height: self.height,
            column_azimuth_rad: az,
            row_elevation_rad: el,
            row_reference_from_scanner: Vec::new(),
            range_m: vec![f32::NAN; self.width * self.height],
            row_time_offset_s: Vec::new(),
            column_time_offset_s: Vec::new(),
            deskew: None,
        }
    }

    /// Ray cast `model` at `scanner_from_target` with range noise.
    pub fn render<R: Rng>(
        &self,
        model: &MatchModel,
        scanner_from_target: &Isometry3<f64>,
        rng: &mut R,
    ) -> SyntheticFrame {
        let mut range = self.empty_frame();
        let mut labels = vec![0u16; self.width * self.height];
        let inv = scanner_from_target.inverse();
        let o = inv * Point3::origin();
        let o = parry3d::math::Point::new(o.x as f32, o.y as f32, o.z as f32);
        let composite = CompositeShapeRef(&model.mesh);
        for r in 0..self.height {
            for c in 0..self.width {
                let d = inv.rotation * range.direction(r, c);
                let ray = Ray::new(
                    o,
                    parry3d::math::Vector::new(d.x as f32, d.y as f32, d.z as f32),
                );
                if let Some((tri, toi)) = composite.cast_local_ray(&ray, 1.0e4, false) {
                    let t = f64::from(toi);
                    let n: f64 = StandardNormal.sample(rng);
                    let sigma = self.range_sigma_m + self.range_sigma_per_m * t;
                    range.range_m[r * self.width + c] = (t + n * sigma) as f32;
                    labels[r * self.width + c] = model
                        .face_of_triangle
                        .get(tri as usize)
                        .copied()
                        .unwrap_or(0);
                }
            }
        }
        SyntheticFrame { range, labels }
    }

    /// The feature map an ideal segmentation of `frame` produces (see the module documentation).
    pub fn feature_map<R: Rng>(
        &self,
        model: &MatchModel,
        scanner_from_target: &Isometry3<f64>,
        frame: &SyntheticFrame,
        rng: &mut R,
    ) -> FeatureMap {
        let w = self.width;
        let pixel_solid_angle =
            (self.fov_az_rad / self.width as f64) * (self.fov_el_rad / self.height as f64);
        let mut groups: BTreeMap<u16, Vec<(usize, Point3<f64>)>> = BTreeMap::new();
        for r in 0..self.height {
            for c in 0..w {
                let l = frame.labels[r * w + c];
                if let (true, Some(rg)) = (l != 0, frame.range.range(r, c)) {
                    groups
                        .entry(l)
                        .or_default()
                        .push((r * w + c, Point3::from(frame.range.direction(r, c) * rg)));
                }
            }
        }
        let mut map = FeatureMap {
            image_width: w as u32,
            image_height: self.height as u32,
            valid_pixels: frame.range.valid_pixels() as u32,
            ..Default::default()
        };
        let mut surface_of_label: BTreeMap<u16, u32> = BTreeMap::new();
        for (&label, pts) in &groups {
            if pts.len() < self.min_region_pixels {
                map.noise_regions += 1;
                map.noise_pixels += pts.len() as u32;
                continue;
            }
            let n_f = pts.len() as f64;
            let centroid =
                Point3::from(pts.iter().fold(Vector3::zeros(), |s, p| s + p.1.coords) / n_f);
            let mut scatter = Matrix3::zeros();
            for (_, p) in pts {
                let d = p - centroid;
                scatter += d * d.transpose();
            }
            let eig = scatter.symmetric_eigen();
            let k = eig.eigenvalues.imin();
            let mut normal: Vector3<f64> = eig.eigenvectors.column(k).into();
            if normal.dot(&centroid.coords) > 0.0 {
                normal = -normal;
            }
            let sigma = self.range_sigma_m + self.range_sigma_per_m * centroid.coords.norm();
            let cos_inc = normal.dot(&(-centroid.coords.normalize())).abs().max(0.1);
            let area: f64 = pts
                .iter()
                .map(|(_, p)| p.coords.norm_squared() * pixel_solid_angle)
                .sum::<f64>()
                / cos_inc;
            let face = model.faces.iter().find(|f| f.face_id == label);
            let id = surface_of_label.len() as u32 + 1;
            surface_of_label.insert(label, id);
            let mut s = Surface {
                id,
                normal: MsgVector3 {
                    x: normal.x,
                    y: normal.y,
                    z: normal.z,
                },
                centroid: centroid.into(),
                area_m2: area,
                pixel_count: pts.len() as u32,
                mean_reflectance: 0.5,
                fit_rms_m: sigma,
                ..Default::default()
            };
            // Fit covariance of the plane: normal tilt about each in-plane axis has variance
            // sigma² / (eigenvalue of the scatter along that axis); offset at the centroid sigma² / N.
            let normal_cov = {
                let mut c = Matrix3::zeros();
                for j in 0..3 {
                    if j != k {
                        let v: Vector3<f64> = eig.eigenvectors.column(j).into();
                        c += v * v.transpose() * (sigma * sigma / eig.eigenvalues[j].max(1e-12));
                    }
                }
                c
            };
            match face.map(|f| &f.kind) {
                Some(ModelFaceKind::Cylinder {
                    axis,
                    center,
                    radius_m,
                    length_m,
                }) => {
                    let a = scanner_from_target.rotation * axis;
                    let c = scanner_from_target * center;
                    let sa = sigma / (length_m.max(0.05) * n_f.sqrt());
                    let sp = sigma / n_f.sqrt() * 2.0;
                    let na: Vector3<f64> = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
                    let a = (a + (na - a * a.dot(&na)) * sa).normalize();
                    let np: Vector3<f64> = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
                    let along = a.dot(&(centroid - c));
                    let p = c + a * along + (np - a * a.dot(&np)) * sp;
                    let rn: f64 = StandardNormal.sample(rng);
                    s.r#type = Surface::TYPE_CYLINDER;
                    s.parameters = vec![a.x, a.y, a.z, p.x, p.y, p.z, radius_m + rn * sp];
                    let mut cov = vec![0.0; 49];
                    for i in 0..3 {
                        cov[i * 7 + i] = sa * sa;
                        cov[(i + 3) * 7 + i + 3] = sp * sp;
                    }
                    cov[48] = sp * sp;
                    s.parameter_covariance = cov;
                    let radial = (centroid - p) - a * a.dot(&(centroid - p));
                    let nn = radial.try_normalize(1e-9).unwrap_or(normal);
                    s.normal = MsgVector3 {
                        x: nn.x,
                        y: nn.y,
                        z: nn.z,
                    };
                }
                Some(ModelFaceKind::Sphere { center, radius_m }) => {
                    let c = scanner_from_target * center;
                    let sp = sigma / n_f.sqrt() * 2.0;
                    let np: Vector3<f64> = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
                    let c = c + np * sp;
                    s.r#type = Surface::TYPE_SPHERE;
                    s.parameters = vec![c.x, c.y, c.z, *radius_m];
                    let mut cov = vec![0.0; 16];
                    for i in 0..4 {
                        cov[i * 4 + i] = sp * sp;
                    }
                    s.parameter_covariance = cov;
                    let nn = (centroid - c).try_normalize(1e-9).unwrap_or(normal);
                    s.normal = MsgVector3 {
                        x: nn.x,
                        y: nn.y,
                        z: nn.z,
                    };
                }
                _ => {
                    let d = normal.dot(&centroid.coords);
                    s.r#type = Surface::TYPE_PLANE;
                    s.parameters = vec![normal.x, normal.y, normal.z, d];
                    // Covariance over (n, d) with d = n·c: Var(d) = cᵀ Σn c + sigma²/N.
                    let mut cov = Matrix4::zeros();
                    cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&normal_cov);
                    let cn = normal_cov * centroid.coords;
                    for i in 0..3 {
                        cov[(i, 3)] = cn[i];
                        cov[(3, i)] = cn[i];
                    }
                    cov[(3, 3)] = centroid.coords.dot(&cn) + sigma * sigma / n_f;
                    s.parameter_covariance = cov.transpose().iter().copied().collect();
                }
            }
            map.surfaces.push(s);
        }
        // Adjacency and edges from 4-neighbour label changes.
        let mut touching: BTreeMap<(u32, u32), (usize, usize)> = BTreeMap::new();
        for r in 0..self.height {
            for c in 0..w {
                let a = frame.labels[r * w + c];
                let Some(&sa) = surface_of_label.get(&a) else {
                    continue;
                };
                for (rr, cc) in [(r + 1, c), (r, c + 1)] {
                    if rr >= self.height || cc >= w {
                        continue;
                    }
                    let b = frame.labels[rr * w + cc];
                    let Some(&sb) = surface_of_label.get(&b) else {
                        continue;
                    };
                    if sa == sb {
                        continue;
                    }
                    let (ra, rb) = (
                        frame.range.range(r, c).unwrap_or(0.0),
                        frame.range.range(rr, cc).unwrap_or(0.0),
                    );
                    let step = (ra - rb).abs() > 0.1 + 0.01 * ra;
                    let key = (sa.min(sb), sa.max(sb));
                    let e = touching.entry(key).or_insert((0, 0));
                    if step {
                        e.1 += 1;
                    } else {
                        e.0 += 1;
                    }
                }
            }
        }
        let label_of = |sid: u32| {
            surface_of_label
                .iter()
                .find(|(_, v)| **v == sid)
                .map(|(k, _)| *k)
        };
        for ((sa, sb), (continuous, steps)) in touching {
            if continuous + steps < 2 {
                continue;
            }
            let (Some(la), Some(lb)) = (label_of(sa), label_of(sb)) else {
                continue;
            };
            let convexity = model.faces.iter().find(|f| f.face_id == la).and_then(|_| {
                let ia = model.faces.iter().position(|f| f.face_id == la)?;
                let ib = model.faces.iter().position(|f| f.face_id == lb)?;
                model.pair(ia, ib).edge
            });
            let t = match (continuous >= steps, convexity) {
                (true, Some(Convexity::Convex)) => Edge::TYPE_CONVEX_ROOF,
                (true, Some(Convexity::Concave)) => Edge::TYPE_CONCAVE_ROOF,
                _ => Edge::TYPE_OCCLUDING_STEP,
            };
            let id = map.edges.len() as u32 + 1;
            map.edges.push(Edge {
                id,
                r#type: t,
                surface_a: sa,
                surface_b: sb,
                pixel_count: (continuous + steps) as u32,
                ..Default::default()
            });
            for (x, y) in [(sa, sb), (sb, sa)] {
                if let Some(s) = map.surfaces.iter_mut().find(|s| s.id == x) {
                    s.adjacent_surface_ids.push(y);
                }
            }
        }
        let _ = Point::default();
        map
    }
}
