//! Models learnt from range data taken under controlled conditions — the paper's stated next step
//! ("the satellite encoded models are currently hand built, but will be built from symbolic input
//! constructed from the range data taken under controlled conditions", section 4).
//!
//! Input: feature maps (the symbolic input) of an object scanned at known poses
//! (`scanner_from_target`). Every surface is moved into the body frame; planes are clustered by normal,
//! offset and spatial overlap (coplanar but separate faces stay separate), cylinders by axis line and
//! radius, spheres by centre. A plane cluster's face is the convex hull of its members' boundary
//! polygons; a cylinder's length is the extent of its boundary points along the axis. The output is an
//! `fts_models` model file: one OBJ mesh part holding every planar face (one-sided, counter-clockwise
//! about the outward normal the scanner saw) plus `cylinder` (without caps: the caps are learnt as
//! planes) and `sphere` parts.
//!
//! Clustering alone also keeps **phantoms**: a segmentation sometimes fits a cylinder to pixels of
//! several parts (the dish rim with the mast and the bus edge behind it, an array seen edge-on), and
//! such a surface hangs in space where the object has nothing. A phantom in front of real surfaces
//! makes every view of the true pose look see-through, so a verification against the range points
//! prefers a wrong (for the box satellite, 180°-flipped) pose whose phantom falls off the object.
//! [`LearntModel::carve`] checks every learnt surface against the training scans themselves (space
//! carving): a beam that meets the surface but returns from farther behind it, or not at all, saw
//! through it; a surface seen through on more than `max_see_through_fraction` of the beams that meet
//! it is dropped.

use fts_msgs::msg::{FeatureMap, Surface};
use nalgebra::{Isometry3, Point2, Point3, UnitQuaternion, Vector3};
use std::fmt::Write as _;

/// Clustering tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnSettings {
    /// Planes within this normal angle are candidates for one face [rad].
    pub plane_angle_rad: f64,
    /// ... and within this offset [m].
    pub plane_distance_m: f64,
    /// ... and whose boundary points come this close [m].
    pub merge_gap_m: f64,
    /// Cylinder axes within this angle are one cylinder [rad].
    pub axis_angle_rad: f64,
    /// ... and whose axis lines pass this close [m].
    pub axis_distance_m: f64,
    /// ... with radii within this fraction.
    pub radius_fraction: f64,
    /// Surfaces with fewer pixels are ignored.
    pub min_pixels: u32,
    /// Learnt faces smaller than this are dropped [m²].
    pub min_face_area_m2: f64,
    /// Carving: a beam meeting a learnt surface at range `t` confirms it when the scan returned within
    /// `carve_tolerance_m + carve_tolerance_fraction · t` of `t` [m].
    pub carve_tolerance_m: f64,
    /// ... range-proportional part [-].
    pub carve_tolerance_fraction: f64,
    /// Carving: a surface seen through (a return farther behind it, or none) on more than this share of
    /// the unoccluded beams that meet it is a phantom and dropped [0..1].
    pub max_see_through_fraction: f64,
    /// Carving: every k-th pixel of a training scan is cast [px].
    pub carve_pixel_stride: usize,
}

impl Default for LearnSettings {
    fn default() -> Self {
        Self {
            plane_angle_rad: 0.06,
            plane_distance_m: 0.04,
            merge_gap_m: 0.12,
            axis_angle_rad: 0.1,
            axis_distance_m: 0.05,
            radius_fraction: 0.3,
            min_pixels: 30,
            min_face_area_m2: 0.002,
            carve_tolerance_m: 0.05,
            carve_tolerance_fraction: 0.002,
            max_see_through_fraction: 0.25,
            carve_pixel_stride: 2,
        }
    }
}

/// A learnt planar face.
#[derive(Debug, Clone, PartialEq)]
pub struct LearntPlane {
    /// Outward unit normal (body frame).
    pub normal: Vector3<f64>,
    /// Offset [m].
    pub offset_m: f64,
    /// Convex boundary, counter-clockwise about the normal [m].
    pub polygon: Vec<Point3<f64>>,
    /// Mean reflectance of the member surfaces.
    pub reflectance: f64,
    /// Member surfaces (over all views).
    pub members: usize,
}

/// A learnt cylinder.
#[derive(Debug, Clone, PartialEq)]
pub struct LearntCylinder {
    /// Unit axis.
    pub axis: Vector3<f64>,
    /// Centre of the axis segment [m].
    pub center: Point3<f64>,
    /// Radius [m].
    pub radius_m: f64,
    /// Length [m].
    pub length_m: f64,
    /// Mean reflectance.
    pub reflectance: f64,
    /// Member surfaces.
    pub members: usize,
}

/// A learnt sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct LearntSphere {
    /// Centre [m].
    pub center: Point3<f64>,
    /// Radius [m].
    pub radius_m: f64,
    /// Mean reflectance.
    pub reflectance: f64,
}

/// A learnt model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LearntModel {
    /// Planar faces.
    pub planes: Vec<LearntPlane>,
    /// Cylinders.
    pub cylinders: Vec<LearntCylinder>,
    /// Spheres.
    pub spheres: Vec<LearntSphere>,
}

/// Why nothing could be learnt.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// No view had a usable surface.
    #[error(
        "no usable surface in {views} views: nothing to learn (check the scans and min_pixels)"
    )]
    NoSurfaces {
        /// Views given.
        views: usize,
    },
}

struct PlaneAcc {
    n_sum: Vector3<f64>,
    d_sum: f64,
    w_sum: f64,
    points: Vec<Point3<f64>>,
    refl_sum: f64,
    members: usize,
}

impl PlaneAcc {
    fn normal(&self) -> Vector3<f64> {
        self.n_sum.normalize()
    }
    fn offset(&self) -> f64 {
        self.d_sum / self.w_sum
    }
}

struct CylAcc {
    a_sum: nalgebra::Matrix3<f64>,
    p_sum: Vector3<f64>,
    r_sum: f64,
    w_sum: f64,
    points: Vec<Point3<f64>>,
    refl_sum: f64,
    members: usize,
}

impl CylAcc {
    fn axis(&self) -> Vector3<f64> {
        let e = self.a_sum.symmetric_eigen();
        e.eigenvectors.column(e.eigenvalues.imax()).into()
    }
}

fn min_distance(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    a.iter()
        .flat_map(|p| b.iter().map(move |q| (p - q).norm()))
        .fold(f64::INFINITY, f64::min)
}

/// Learn a model from feature maps of the object at known poses.
///
/// # Errors
/// [`LearnError::NoSurfaces`] when no view has a usable surface.
pub fn learn(
    views: &[(FeatureMap, Isometry3<f64>)],
    s: &LearnSettings,
) -> Result<LearntModel, LearnError> {
    let mut planes: Vec<PlaneAcc> = Vec::new();
    let mut cyls: Vec<CylAcc> = Vec::new();
    let mut spheres: Vec<(Point3<f64>, f64, f64, usize)> = Vec::new();
    for (map, scanner_from_target) in views {
        let inv = scanner_from_target.inverse();
        for surf in &map.surfaces {
            if surf.pixel_count < s.min_pixels || !surf.parameters.iter().all(|x| x.is_finite()) {
                continue;
            }
            let boundary: Vec<Point3<f64>> = surf
                .boundary
                .iter()
                .map(|p| inv * Point3::new(p.x, p.y, p.z))
                .filter(|p| p.coords.iter().all(|c| c.is_finite()))
                .collect();
            let w = surf.area_m2.max(1e-6);
            let refl = f64::from(surf.mean_reflectance).clamp(0.0, 1.0);
            match (surf.r#type, surf.parameters.len()) {
                (Surface::TYPE_PLANE, 4) if boundary.len() >= 3 => {
                    let n = inv.rotation
                        * Vector3::new(surf.parameters[0], surf.parameters[1], surf.parameters[2]);
                    let Some(n) = n.try_normalize(1e-9) else {
                        continue;
                    };
                    let c = inv * Point3::new(surf.centroid.x, surf.centroid.y, surf.centroid.z);
                    let d = n.dot(&c.coords);
                    let found = planes.iter_mut().find(|pl| {
                        let pn = pl.normal();
                        crate::model::angle(&pn, &n) <= s.plane_angle_rad
                            && (pl.offset() - d).abs() <= s.plane_distance_m
                            && min_distance(&pl.points, &boundary) <= s.merge_gap_m
                    });
                    match found {
                        Some(pl) => {
                            pl.n_sum += n * w;
                            pl.d_sum += d * w;
                            pl.w_sum += w;
                            pl.points.extend(boundary);
                            pl.refl_sum += refl;
                            pl.members += 1;
                        }
                        None => planes.push(PlaneAcc {
                            n_sum: n * w,
                            d_sum: d * w,
                            w_sum: w,
                            points: boundary,
                            refl_sum: refl,
                            members: 1,
                        }),
                    }
                }
                (Surface::TYPE_CYLINDER, 7) => {
                    let p = &surf.parameters;
                    let Some(a) =
                        (inv.rotation * Vector3::new(p[0], p[1], p[2])).try_normalize(1e-9)
                    else {
                        continue;
                    };
                    let q = inv * Point3::new(p[3], p[4], p[5]);
                    let r = p[6];
                    let mut pts = boundary;
                    pts.push(inv * Point3::new(surf.centroid.x, surf.centroid.y, surf.centroid.z));
                    let found = cyls.iter_mut().find(|c| {
                        let ca = c.axis();
                        let cp = Point3::from(c.p_sum / c.w_sum);
                        let d = q - cp;
                        crate::model::folded_angle(&ca, &a) <= s.axis_angle_rad
                            && (d - ca * ca.dot(&d)).norm() <= s.axis_distance_m
                            && (c.r_sum / c.w_sum - r).abs() <= s.radius_fraction * r
                    });
                    match found {
                        Some(c) => {
                            let ca = c.axis();
                            // Move the axis point to the projection nearest the running mean.
                            let cp = Point3::from(c.p_sum / c.w_sum);
                            let q2 = q + a * a.dot(&(cp - q));
                            let _ = ca;
                            c.a_sum += a * a.transpose() * w;
                            c.p_sum += q2.coords * w;
                            c.r_sum += r * w;
                            c.w_sum += w;
                            c.points.extend(pts);
                            c.refl_sum += refl;
                            c.members += 1;
                        }
                        None => cyls.push(CylAcc {
                            a_sum: a * a.transpose() * w,
                            p_sum: q.coords * w,
                            r_sum: r * w,
                            w_sum: w,
                            points: pts,
                            refl_sum: refl,
                            members: 1,
                        }),
                    }
                }
                (Surface::TYPE_SPHERE, 4) => {
                    let p = &surf.parameters;
                    let c = inv * Point3::new(p[0], p[1], p[2]);
                    match spheres.iter_mut().find(|(sc, sr, _, _)| {
                        (sc.coords - c.coords).norm() <= s.axis_distance_m.max(0.2 * sr)
                    }) {
                        Some(e) => {
                            let k = e.3 as f64;
                            e.0 = Point3::from((e.0.coords * k + c.coords) / (k + 1.0));
                            e.1 = (e.1 * k + p[3]) / (k + 1.0);
                            e.2 = (e.2 * k + refl) / (k + 1.0);
                            e.3 += 1;
                        }
                        None => spheres.push((c, p[3], refl, 1)),
                    }
                }
                _ => {}
            }
        }
    }
    let mut out = LearntModel::default();
    for pl in &planes {
        let n = pl.normal();
        let d = pl.offset();
        let (u, v) = crate::model::basis(&n);
        // (u, v, n) is right-handed, so counter-clockwise in (u, v) is counter-clockwise about n.
        let pts2: Vec<Point2<f64>> = pl
            .points
            .iter()
            .map(|p| Point2::new(u.dot(&p.coords), v.dot(&p.coords)))
            .collect();
        let hull = convex_hull(&pts2);
        if hull.len() < 3 {
            continue;
        }
        let polygon: Vec<Point3<f64>> = hull
            .iter()
            .map(|q| Point3::from(u * q.x + v * q.y + n * d))
            .collect();
        let area = polygon_area(&hull);
        if area < s.min_face_area_m2 {
            continue;
        }
        out.planes.push(LearntPlane {
            normal: n,
            offset_m: d,
            polygon,
            reflectance: pl.refl_sum / pl.members as f64,
            members: pl.members,
        });
    }
    for c in &cyls {
        let a = c.axis();
        let p = Point3::from(c.p_sum / c.w_sum);
        let ts: Vec<f64> = c.points.iter().map(|q| a.dot(&(q - p))).collect();
        let (lo, hi) = ts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
                (l.min(*t), h.max(*t))
            });
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        out.cylinders.push(LearntCylinder {
            axis: a,
            center: p + a * (0.5 * (lo + hi)),
            radius_m: c.r_sum / c.w_sum,
            length_m: hi - lo,
            reflectance: c.refl_sum / c.members as f64,
            members: c.members,
        });
    }
    for (c, r, refl, _) in spheres {
        out.spheres.push(LearntSphere {
            center: c,
            radius_m: r,
            reflectance: refl,
        });
    }
    if out.planes.is_empty() && out.cylinders.is_empty() && out.spheres.is_empty() {
        return Err(LearnError::NoSurfaces { views: views.len() });
    }
    Ok(out)
}

/// Andrew's monotone chain, counter-clockwise, without collinear points.
pub fn convex_hull(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut p: Vec<Point2<f64>> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut lower: Vec<Point2<f64>> = Vec::new();
    for q in &p {
        while lower.len() >= 2
            && cross(&lower[lower.len() - 2], &lower[lower.len() - 1], q) <= 1e-12
        {
            lower.pop();
        }
        lower.push(*q);
    }
    let mut upper: Vec<Point2<f64>> = Vec::new();
    for q in p.iter().rev() {
        while upper.len() >= 2
            && cross(&upper[upper.len() - 2], &upper[upper.len() - 1], q) <= 1e-12
        {
            upper.pop();
        }
        upper.push(*q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

fn polygon_area(p: &[Point2<f64>]) -> f64 {
    let mut a = 0.0;
    for (i, q) in p.iter().enumerate() {
        let r = p[(i + 1) % p.len()];
        a += q.x * r.y - r.x * q.y;
    }
    0.5 * a
}

/// What the training scans say about one learnt surface ([`LearntModel::carve`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CarveCounts {
    /// Beams that returned on the surface.
    pub confirmed: usize,
    /// Beams that went through it (a return farther behind, or no return).
    pub see_through: usize,
    /// Beams that returned in front of it (hidden by another part: says nothing).
    pub occluded: usize,
}

impl CarveCounts {
    /// Share of the unoccluded beams meeting the surface that went through it (0 when none met it).
    pub fn see_through_fraction(&self) -> f64 {
        let n = self.confirmed + self.see_through;
        if n == 0 {
            0.0
        } else {
            self.see_through as f64 / n as f64
        }
    }
}

/// Which learnt surface [`LearntModel::carve`] dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearntSurface {
    /// Index into [`LearntModel::planes`] (before the removal).
    Plane(usize),
    /// Index into [`LearntModel::cylinders`] (before the removal).
    Cylinder(usize),
    /// Index into [`LearntModel::spheres`] (before the removal).
    Sphere(usize),
}

/// Distance along the ray `o + t·d` (`d` unit) to the convex polygon of `p`, if it meets it.
fn ray_plane(p: &LearntPlane, o: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
    let den = p.normal.dot(d);
    if den.abs() < 1e-9 {
        return None;
    }
    let t = (p.offset_m - p.normal.dot(&o.coords)) / den;
    if t <= 0.0 {
        return None;
    }
    let x = o + d * t;
    let n = p.polygon.len();
    (0..n)
        .all(|i| {
            let (a, b) = (p.polygon[i], p.polygon[(i + 1) % n]);
            p.normal.dot(&(b - a).cross(&(x - a))) >= -1e-9
        })
        .then_some(t)
}

/// Distance along the ray to the side of the finite cylinder `c` (no caps), if it meets it.
fn ray_cylinder(c: &LearntCylinder, o: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
    let a = c.axis;
    let w = o - c.center;
    let dp = d - a * a.dot(d);
    let wp = w - a * a.dot(&w);
    let qa = dp.norm_squared();
    if qa < 1e-12 {
        return None;
    }
    let qb = 2.0 * dp.dot(&wp);
    let qc = wp.norm_squared() - c.radius_m * c.radius_m;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)]
        .into_iter()
        .find(|&t| t > 0.0 && a.dot(&(w + d * t)).abs() <= 0.5 * c.length_m)
}

/// Distance along the ray to the sphere `s`, if it meets it.
fn ray_sphere(s: &LearntSphere, o: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
    let w = o - s.center;
    let b = w.dot(d);
    let disc = b * b - (w.norm_squared() - s.radius_m * s.radius_m);
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    [-b - sq, -b + sq].into_iter().find(|&t| t > 0.0)
}

impl LearntModel {
    /// Count, for every learnt surface (planes, then cylinders, then spheres), what the beams of the
    /// training scans (`(range frame, scanner_from_target)`, the frames the feature maps came from) that
    /// meet it measured. Every `carve_pixel_stride`-th pixel in both directions is cast.
    pub fn carve_counts(
        &self,
        scans: &[(&crate::scene::RangeFrame, Isometry3<f64>)],
        s: &LearnSettings,
    ) -> Vec<CarveCounts> {
        let n = self.planes.len() + self.cylinders.len() + self.spheres.len();
        let mut out = vec![CarveCounts::default(); n];
        let stride = s.carve_pixel_stride.max(1);
        for (frame, scanner_from_target) in scans {
            let inv = scanner_from_target.inverse();
            let o = inv * Point3::origin();
            for r in (0..frame.height).step_by(stride) {
                for c in (0..frame.width).step_by(stride) {
                    let d = inv.rotation * frame.direction(r, c);
                    let measured = frame.range(r, c);
                    let hits = self
                        .planes
                        .iter()
                        .map(|p| ray_plane(p, &o, &d))
                        .chain(self.cylinders.iter().map(|cy| ray_cylinder(cy, &o, &d)))
                        .chain(self.spheres.iter().map(|sp| ray_sphere(sp, &o, &d)));
                    for (k, t) in hits.enumerate() {
                        let Some(t) = t else { continue };
                        let tol = s.carve_tolerance_m + s.carve_tolerance_fraction * t;
                        match measured {
                            Some(m) if (m - t).abs() <= tol => out[k].confirmed += 1,
                            Some(m) if m < t => out[k].occluded += 1,
                            _ => out[k].see_through += 1,
                        }
                    }
                }
            }
        }
        out
    }

    /// Drop the phantom surfaces: those the training scans saw through on more than
    /// `max_see_through_fraction` of the unoccluded beams meeting them ([`Self::carve_counts`]), and
    /// those no beam confirmed. Returns what was dropped, with its counts.
    pub fn carve(
        &mut self,
        scans: &[(&crate::scene::RangeFrame, Isometry3<f64>)],
        s: &LearnSettings,
    ) -> Vec<(LearntSurface, CarveCounts)> {
        let counts = self.carve_counts(scans, s);
        let phantom = |c: &CarveCounts| {
            c.confirmed == 0 || c.see_through_fraction() > s.max_see_through_fraction
        };
        let (np, nc) = (self.planes.len(), self.cylinders.len());
        let mut dropped = Vec::new();
        for (k, c) in counts.iter().enumerate() {
            if phantom(c) {
                let which = if k < np {
                    LearntSurface::Plane(k)
                } else if k < np + nc {
                    LearntSurface::Cylinder(k - np)
                } else {
                    LearntSurface::Sphere(k - np - nc)
                };
                dropped.push((which, *c));
            }
        }
        let mut k = 0;
        self.planes.retain(|_| {
            k += 1;
            !phantom(&counts[k - 1])
        });
        self.cylinders.retain(|_| {
            k += 1;
            !phantom(&counts[k - 1])
        });
        self.spheres.retain(|_| {
            k += 1;
            !phantom(&counts[k - 1])
        });
        dropped
    }
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", v[0], v[1], v[2])
}

impl LearntModel {
    /// The model file (YAML, fts_models format) and its OBJ mesh (`obj_file` is the name written in
    /// the YAML, relative to it). `feature_points` are copied in (named points are a designer's
    /// choice, not something a scan can learn).
    pub fn to_files(
        &self,
        id: &str,
        description: &str,
        obj_file: &str,
        feature_points: &[(String, Point3<f64>)],
    ) -> (String, String) {
        let mut obj = String::from(
            "# Learnt planar faces (model_matching learn_model), body frame, outward CCW.\n",
        );
        let mut yaml = String::new();
        let _ = writeln!(
            yaml,
            "# Learnt by model_matching's learn_model from range scans at known poses."
        );
        let _ = writeln!(
            yaml,
            "# Format: fts_models (see config/models/box_satellite.yaml)."
        );
        let _ = writeln!(yaml, "id: {id}");
        let _ = writeln!(yaml, "description: {}", serde_json_escape(description));
        let _ = writeln!(yaml, "parts:");
        if !self.planes.is_empty() {
            let mut base = 1usize;
            for (k, p) in self.planes.iter().enumerate() {
                let _ = writeln!(obj, "o face_{k}");
                for v in &p.polygon {
                    let _ = writeln!(obj, "v {:.6} {:.6} {:.6}", v.x, v.y, v.z);
                }
                let idx: Vec<String> = (0..p.polygon.len())
                    .map(|i| (base + i).to_string())
                    .collect();
                let _ = writeln!(obj, "f {}", idx.join(" "));
                base += p.polygon.len();
            }
            let refl =
                self.planes.iter().map(|p| p.reflectance).sum::<f64>() / self.planes.len() as f64;
            let _ = writeln!(yaml, "  - name: faces");
            let _ = writeln!(yaml, "    reflectivity: {:.3}", refl.clamp(0.01, 1.0));
            let _ = writeln!(yaml, "    mesh: {{file: {obj_file}, scale: 1.0}}");
        }
        for (k, c) in self.cylinders.iter().enumerate() {
            let q = UnitQuaternion::rotation_between(&Vector3::z(), &c.axis).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            });
            let (r, p, y) = q.euler_angles();
            let _ = writeln!(yaml, "  - name: cylinder_{k}");
            let _ = writeln!(
                yaml,
                "    xyz: {}",
                fmt3(&[c.center.x, c.center.y, c.center.z])
            );
            let _ = writeln!(yaml, "    rpy: {}", fmt3(&[r, p, y]));
            let _ = writeln!(
                yaml,
                "    reflectivity: {:.3}",
                c.reflectance.clamp(0.01, 1.0)
            );
            let _ = writeln!(
                yaml,
                "    cylinder: {{radius: {:.6}, length: {:.6}, caps: false}}",
                c.radius_m, c.length_m
            );
        }
        for (k, s) in self.spheres.iter().enumerate() {
            let _ = writeln!(yaml, "  - name: sphere_{k}");
            let _ = writeln!(
                yaml,
                "    xyz: {}",
                fmt3(&[s.center.x, s.center.y, s.center.z])
            );
            let _ = writeln!(
                yaml,
                "    reflectivity: {:.3}",
                s.reflectance.clamp(0.01, 1.0)
            );
            let _ = writeln!(yaml, "    sphere: {{radius: {:.6}}}", s.radius_m);
        }
        if !feature_points.is_empty() {
            let _ = writeln!(yaml, "feature_points:");
            for (n, p) in feature_points {
                let _ = writeln!(yaml, "  {n}: {}", fmt3(&[p.x, p.y, p.z]));
            }
        }
        (yaml, obj)
    }
}

fn serde_json_escape(s: &str) -> String {
    let mut out = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_interior_points() {
        let pts: Vec<Point2<f64>> = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.2, 0.7),
            (0.5, 0.0),
        ]
        .iter()
        .map(|(x, y)| Point2::new(*x, *y))
        .collect();
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!(
            (polygon_area(&h) - 1.0).abs() < 1e-12,
            "counter-clockwise, unit area"
        );
    }

    #[test]
    fn no_views_is_an_error() {
        assert_eq!(
            learn(&[], &LearnSettings::default()),
            Err(LearnError::NoSurfaces { views: 0 })
        );
    }
}
