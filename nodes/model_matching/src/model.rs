//! Matching-side view of an [`fts_models::ObjectModel`]: oriented faces (a two-sided plate becomes two
//! oriented faces), the pairwise tables the interpretation tree prunes with (angles between normals and
//! axes, signed distance ranges of one face to another's plane, the largest point-to-point distance of
//! two faces, adjacency and edge convexity), feature points, symmetry and a triangle mesh for verifying
//! hypotheses against raw range points (section 4 of the paper: prototypical feature-based models).

use fts_models::{Convexity, FaceKind, ObjectModel};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d::shape::TriMesh;

/// Geometry of an oriented model face in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelFaceKind {
    /// `normal · x = offset_m`, normal outward (for this orientation of a two-sided plate).
    Plane {
        /// Unit outward normal.
        normal: Vector3<f64>,
        /// Offset [m].
        offset_m: f64,
    },
    /// Cylinder side.
    Cylinder {
        /// Unit axis.
        axis: Vector3<f64>,
        /// Centre of the axis segment [m].
        center: Point3<f64>,
        /// Radius [m].
        radius_m: f64,
        /// Length [m].
        length_m: f64,
    },
    /// Sphere.
    Sphere {
        /// Centre [m].
        center: Point3<f64>,
        /// Radius [m].
        radius_m: f64,
    },
}

/// One oriented face of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFace {
    /// `face_id` of the model face (two orientations of a plate share it).
    pub face_id: u16,
    /// Face name (`part.face`), with a `-` suffix for the back of a two-sided plate.
    pub name: String,
    /// Geometry.
    pub kind: ModelFaceKind,
    /// Area [m²] (one side).
    pub area_m2: f64,
    /// Area centroid of the face (for planes the polygon centroid) [m].
    pub centroid: Point3<f64>,
    /// Points on the face boundary (polygon vertices, rim samples) used for distance ranges [m].
    pub samples: Vec<Point3<f64>>,
    /// RMS distance of the face's points from its centroid [m] (a size for weak priors).
    pub radius_of_gyration_m: f64,
    /// Model faces this oriented face stands for: `[face_id]`, or for a rounded edge (see
    /// [`MatchModel::new`]) the two planar faces it merges.
    pub parts: Vec<u16>,
    /// Area of this face and every coplanar oriented face of the model [m²]: a segmentation may
    /// report coplanar neighbours (a deployed panel flush with a bus face) as one surface.
    pub coplanar_area_m2: f64,
}

/// Pairwise relation of two oriented faces, precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FacePair {
    /// Angle between the directions of the two faces [rad]: normals for plane–plane, normal and axis
    /// folded to [0, pi/2] for plane–cylinder, axes folded for cylinder–cylinder; NaN when undefined
    /// (spheres).
    pub angle_rad: f64,
    /// Range of the signed distance of face `a`'s points to face `b`'s plane [m] (NaN unless `b` is a
    /// plane).
    pub distance_to_plane_m: [f64; 2],
    /// Largest distance between a point of face `a` and a point of face `b` [m].
    pub max_distance_m: f64,
    /// The faces share an edge: its convexity.
    pub edge: Option<Convexity>,
}

/// A model prepared for matching.
pub struct MatchModel {
    /// Model id.
    pub id: String,
    /// Oriented faces.
    pub faces: Vec<ModelFace>,
    /// `pairs[a * n + b]`.
    pairs: Vec<FacePair>,
    /// Named feature points [m].
    pub feature_points: Vec<(String, Point3<f64>)>,
    /// Symmetry rotations (identity first) about the body origin.
    pub symmetry: Vec<UnitQuaternion<f64>>,
    /// Model vertices: position and the face ids meeting there.
    pub vertices: Vec<(Point3<f64>, Vec<u16>)>,
    /// Triangle mesh in the body frame (f32, parry3d) for ray casting.
    pub mesh: TriMesh,
    /// `face_id` of each mesh triangle.
    pub face_of_triangle: Vec<u16>,
    /// Outward unit normal of each mesh triangle (body frame).
    pub triangle_normals: Vec<Vector3<f64>>,
    /// Radius of a sphere about the body origin containing the model [m].
    pub bounding_radius_m: f64,
    /// Total surface area [m²].
    pub surface_area_m2: f64,
}

impl std::fmt::Debug for MatchModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MatchModel")
            .field("id", &self.id)
            .field("faces", &self.faces.len())
            .field("triangles", &self.face_of_triangle.len())
            .finish()
    }
}

/// Why a model cannot be used for matching.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelPrepError {
    /// The model has no faces.
    #[error("model `{0}` has no faces to match")]
    NoFaces(String),
    /// The triangulation could not be turned into a ray-cast mesh.
    #[error("model `{id}`: triangle mesh rejected: {reason}")]
    Mesh {
        /// Model id.
        id: String,
        /// parry3d's reason.
        reason: String,
    },
}

/// Chord error of the triangulation used for verification and the point-to-plane refinement [m].
/// 0.5 mm (was 5 mm): the facets of a coarser mesh lie inside the curved surfaces by up to the chord
/// error (2/3 of it on average), a model error the point fit turns into a pose bias: truss_strut's
/// 0.1 m tube (10 facets at 5 mm) was fitted 2.9 mm off on strut_retrieval, every frame the same.
/// At 0.5 mm the tube has 32 facets and the bias is below 0.1 mm.
pub const MESH_CHORD_ERROR_M: f64 = 0.0005;

impl MatchModel {
    /// Prepare a model.
    ///
    /// # Errors
    /// [`ModelPrepError`] for a model without faces or a degenerate triangulation.
    pub fn new(model: &ObjectModel) -> Result<Self, ModelPrepError> {
        let mut faces = Vec::new();
        for f in &model.faces {
            match &f.kind {
                FaceKind::Plane {
                    normal,
                    offset_m,
                    polygon,
                } => {
                    let centroid = polygon_centroid(polygon, normal);
                    let rg = rms_distance(polygon, &centroid);
                    faces.push(ModelFace {
                        face_id: f.face_id,
                        name: f.name.clone(),
                        kind: ModelFaceKind::Plane {
                            normal: normal.into_inner(),
                            offset_m: *offset_m,
                        },
                        area_m2: f.area_m2,
                        centroid,
                        samples: polygon.clone(),
                        radius_of_gyration_m: rg,
                        parts: vec![f.face_id],
                        coplanar_area_m2: f.area_m2,
                    });
                    if f.two_sided {
                        faces.push(ModelFace {
                            face_id: f.face_id,
                            name: format!("{}-", f.name),
                            kind: ModelFaceKind::Plane {
                                normal: -normal.into_inner(),
                                offset_m: -offset_m,
                            },
                            area_m2: f.area_m2,
                            centroid,
                            samples: polygon.clone(),
                            radius_of_gyration_m: rg,
                            parts: vec![f.face_id],
                            coplanar_area_m2: f.area_m2,
                        });
                    }
                }
                FaceKind::Cylinder {
                    axis,
                    center,
                    radius_m,
                    length_m,
                } => {
                    let a = axis.into_inner();
                    let (u, v) = basis(&a);
                    let mut samples = Vec::new();
                    for end in [-0.5, 0.5] {
                        for k in 0..16 {
                            let t = f64::from(k) * std::f64::consts::TAU / 16.0;
                            samples.push(
                                center
                                    + a * (end * length_m)
                                    + (u * t.cos() + v * t.sin()) * *radius_m,
                            );
                        }
                    }
                    let rg = (radius_m * radius_m + length_m * length_m / 12.0).sqrt();
                    faces.push(ModelFace {
                        face_id: f.face_id,
                        name: f.name.clone(),
                        kind: ModelFaceKind::Cylinder {
                            axis: a,
                            center: *center,
                            radius_m: *radius_m,
                            length_m: *length_m,
                        },
                        area_m2: f.area_m2,
                        centroid: *center,
                        samples,
                        radius_of_gyration_m: rg,
                        parts: vec![f.face_id],
                        coplanar_area_m2: f.area_m2,
                    });
                }
                FaceKind::Sphere { center, radius_m } => {
                    let mut samples = Vec::new();
                    for d in [Vector3::x(), Vector3::y(), Vector3::z()] {
                        samples.push(center + d * *radius_m);
                        samples.push(center - d * *radius_m);
                    }
                    faces.push(ModelFace {
                        face_id: f.face_id,
                        name: f.name.clone(),
                        kind: ModelFaceKind::Sphere {
                            center: *center,
                            radius_m: *radius_m,
                        },
                        area_m2: f.area_m2,
                        centroid: *center,
                        samples,
                        radius_of_gyration_m: *radius_m,
                        parts: vec![f.face_id],
                        coplanar_area_m2: f.area_m2,
                    });
                }
            }
        }
        if faces.is_empty() {
            return Err(ModelPrepError::NoFaces(model.id.clone()));
        }
        faces.extend(rounded_edges(model, &faces));
        // Coplanar groups: a segmentation may merge coplanar faces into one surface, so a face's area
        // bound and its distance tables cover every face in its plane.
        let groups: Vec<Vec<usize>> = (0..faces.len())
            .map(|a| {
                (0..faces.len())
                    .filter(|&b| {
                        a == b
                            || (coplanar(&faces[a].kind, &faces[b].kind)
                                && boundary_gap(&faces[a], &faces[b]) <= COPLANAR_MERGE_GAP_M)
                    })
                    .collect()
            })
            .collect();
        for (a, g) in groups.iter().enumerate() {
            if g.len() > 1 {
                faces[a].coplanar_area_m2 = g.iter().map(|&b| faces[b].area_m2).sum();
            }
        }
        let group_samples: Vec<Vec<Point3<f64>>> = groups
            .iter()
            .enumerate()
            .map(|(a, g)| {
                if g.len() > 1 {
                    g.iter().flat_map(|&b| faces[b].samples.clone()).collect()
                } else {
                    faces[a].samples.clone()
                }
            })
            .collect();
        let n = faces.len();
        let mut pairs = Vec::with_capacity(n * n);
        for (ia, a) in faces.iter().enumerate() {
            for (ib, b) in faces.iter().enumerate() {
                let (sa, sb) = (&group_samples[ia], &group_samples[ib]);
                let edge = if a.parts.len() > 1 || b.parts.len() > 1 || a.face_id == b.face_id {
                    None
                } else {
                    model
                        .relations
                        .edge_between(a.face_id, b.face_id)
                        .map(|e| e.convexity)
                        .or_else(|| tolerant_edge(model, a, b))
                };
                pairs.push(FacePair {
                    angle_rad: direction_angle(&a.kind, &b.kind),
                    distance_to_plane_m: match b.kind {
                        ModelFaceKind::Plane { normal, offset_m } => {
                            let mut lo = f64::INFINITY;
                            let mut hi = f64::NEG_INFINITY;
                            for p in sa {
                                let d = normal.dot(&p.coords) - offset_m;
                                lo = lo.min(d);
                                hi = hi.max(d);
                            }
                            [lo, hi]
                        }
                        _ => [f64::NAN, f64::NAN],
                    },
                    max_distance_m: sa
                        .iter()
                        .flat_map(|p| sb.iter().map(move |q| (p - q).norm()))
                        .fold(0.0, f64::max),
                    edge,
                });
            }
        }
        let tm = model.triangulate(MESH_CHORD_ERROR_M);
        let vertices: Vec<parry3d::math::Point<f32>> = tm
            .vertices
            .iter()
            .map(|p| parry3d::math::Point::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        let triangle_normals = tm
            .triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    tm.vertices[t[0] as usize],
                    tm.vertices[t[1] as usize],
                    tm.vertices[t[2] as usize],
                );
                (b - a)
                    .cross(&(c - a))
                    .try_normalize(1e-15)
                    .unwrap_or_else(Vector3::z)
            })
            .collect();
        let mesh =
            TriMesh::new(vertices, tm.triangles.clone()).map_err(|e| ModelPrepError::Mesh {
                id: model.id.clone(),
                reason: format!("{e:?}"),
            })?;
        let symmetry = close_group(&model.symmetry);
        Ok(Self {
            id: model.id.clone(),
            faces,
            pairs,
            feature_points: model
                .feature_points
                .iter()
                .map(|(k, v)| (k.clone(), *v))
                .collect(),
            symmetry,
            vertices: model
                .relations
                .vertices
                .iter()
                .map(|v| (v.position, v.faces.clone()))
                .collect(),
            mesh,
            face_of_triangle: tm.face_of_triangle.clone(),
            triangle_normals,
            bounding_radius_m: model.bounding_radius_m(),
            surface_area_m2: model.surface_area_m2(),
        })
    }

    /// The precomputed relation of oriented faces `a` and `b` (indices into [`Self::faces`]).
    pub fn pair(&self, a: usize, b: usize) -> &FacePair {
        &self.pairs[a * self.faces.len() + b]
    }

    /// Every pose equivalent to `scanner_from_target` under the model's symmetry (first = itself).
    pub fn equivalent_poses(&self, scanner_from_target: &Isometry3<f64>) -> Vec<Isometry3<f64>> {
        self.symmetry
            .iter()
            .map(|s| {
                scanner_from_target * Isometry3::from_parts(nalgebra::Translation3::identity(), *s)
            })
            .collect()
    }
}

/// Coplanar faces whose boundaries come this close can be merged by a segmentation (touching or
/// nearly touching; coplanar faces far apart, such as the end fittings of a strut, cannot) [m].
const COPLANAR_MERGE_GAP_M: f64 = 0.05;

/// Smallest distance between the boundaries of two faces (polygon edges sampled at quarter steps).
fn boundary_gap(a: &ModelFace, b: &ModelFace) -> f64 {
    let dense = |f: &ModelFace| -> Vec<Point3<f64>> {
        let n = f.samples.len();
        (0..n)
            .flat_map(|i| {
                let (p, q) = (f.samples[i], f.samples[(i + 1) % n]);
                (0..4).map(move |k| p + (q - p) * (f64::from(k) / 4.0))
            })
            .collect()
    };
    let (sa, sb) = (dense(a), dense(b));
    sa.iter()
        .flat_map(|p| sb.iter().map(move |q| (p - q).norm()))
        .fold(f64::INFINITY, f64::min)
}

/// Two oriented planes within 2° and 1 cm of each other (the same plane, same side).
fn coplanar(a: &ModelFaceKind, b: &ModelFaceKind) -> bool {
    match (a, b) {
        (
            ModelFaceKind::Plane {
                normal: na,
                offset_m: da,
            },
            ModelFaceKind::Plane {
                normal: nb,
                offset_m: db,
            },
        ) => angle(na, nb) < 2f64.to_radians() && (da - db).abs() < 0.01,
        _ => false,
    }
}

/// Smallest and largest angle between the normals of two faces meeting at a convex edge for the edge
/// to be offered as a rounded surface [rad].
const ROUNDED_EDGE_ANGLE_RAD: [f64; 2] = [0.5, 1.75];

/// Rounded edges: two planar faces meeting at a convex edge, as a cylinder. A range segmentation sees
/// a convex edge of narrow faces (a few pixels across: a prism's facets at long range, a small box
/// seen edge-on) as one smooth region and fits it with a cylinder whose axis is parallel to the edge
/// and whose radius lies between the distance of the face centroids from the prism axis and that of
/// the edge. The cylinder of faces `a`, `b`: axis `n_a × n_b`, through the point where the inward
/// normals through the two centroids meet, radius the mean of those two distances, length the
/// overlap of the faces along the axis. Its `parts` are the two faces.
fn rounded_edges(model: &ObjectModel, faces: &[ModelFace]) -> Vec<ModelFace> {
    let mut out = Vec::new();
    for (ia, a) in faces.iter().enumerate() {
        for b in &faces[ia + 1..] {
            let (
                ModelFaceKind::Plane {
                    normal: na,
                    offset_m: da,
                },
                ModelFaceKind::Plane {
                    normal: nb,
                    offset_m: db,
                },
            ) = (&a.kind, &b.kind)
            else {
                continue;
            };
            let convex = model
                .relations
                .edge_between(a.face_id, b.face_id)
                .is_some_and(|e| e.convexity == Convexity::Convex);
            let ang = angle(na, nb);
            if !convex
                || a.face_id == b.face_id
                || !(ROUNDED_EDGE_ANGLE_RAD[0]..=ROUNDED_EDGE_ANGLE_RAD[1]).contains(&ang)
            {
                continue;
            }
            let Some(axis) = na.cross(nb).try_normalize(1e-9) else {
                continue;
            };
            // c_a - t n_a = c_b - s n_b in the plane normal to the axis (least squares).
            let m = nalgebra::Matrix3x2::from_columns(&[-na, *nb]);
            let rhs = b.centroid - a.centroid;
            let Some(ts) = (m.transpose() * m)
                .try_inverse()
                .map(|inv| inv * m.transpose() * rhs)
            else {
                continue;
            };
            let on_axis = a.centroid - na * ts[0];
            // The edge line: the point of both planes nearest the axis point.
            let g = nalgebra::Matrix2::new(1.0, na.dot(nb), na.dot(nb), 1.0);
            let Some(ab) = g.try_inverse().map(|inv| {
                inv * nalgebra::Vector2::new(
                    da - na.dot(&on_axis.coords),
                    db - nb.dot(&on_axis.coords),
                )
            }) else {
                continue;
            };
            let edge_distance = (na * ab[0] + nb * ab[1]).norm();
            let centroid_distance = 0.5 * (ts[0].abs() + ts[1].abs());
            let radius_m = 0.5 * (edge_distance + centroid_distance);
            let extent = |f: &ModelFace| {
                f.samples
                    .iter()
                    .fold([f64::INFINITY, f64::NEG_INFINITY], |e, p| {
                        let x = axis.dot(&(p - on_axis));
                        [e[0].min(x), e[1].max(x)]
                    })
            };
            let (ea, eb) = (extent(a), extent(b));
            let (lo, hi) = (ea[0].max(eb[0]), ea[1].min(eb[1]));
            if !(hi - lo > 1e-3 && radius_m > 1e-3) {
                continue;
            }
            let center = on_axis + axis * (0.5 * (lo + hi));
            let length_m = hi - lo;
            let mut samples = a.samples.clone();
            samples.extend(b.samples.iter().copied());
            // The rounded region may also take in pixels of an end face (a face adjacent to both,
            // across the edge's end): the cubesat body's cylinder at 10 m holds a few of its -z end.
            // Only one end faces the sensor at a time.
            let end_area = faces
                .iter()
                .filter(|f| {
                    f.face_id != a.face_id
                        && f.face_id != b.face_id
                        && model.relations.adjacent(f.face_id, a.face_id)
                        && model.relations.adjacent(f.face_id, b.face_id)
                })
                .map(|f| f.area_m2)
                .fold(0.0, f64::max);
            out.push(ModelFace {
                face_id: a.face_id,
                name: format!("{}+{}", a.name, b.name),
                kind: ModelFaceKind::Cylinder {
                    axis,
                    center,
                    radius_m,
                    length_m,
                },
                area_m2: a.area_m2 + b.area_m2,
                centroid: center,
                samples,
                radius_of_gyration_m: (radius_m * radius_m + length_m * length_m / 12.0).sqrt(),
                parts: vec![a.face_id, b.face_id],
                coplanar_area_m2: a.area_m2 + b.area_m2 + end_area,
            });
        }
    }
    out
}

/// Gap within which two planar faces without any exact edge (learnt models, whose polygons do not
/// meet exactly) count as adjacent [m].
pub const TOLERANT_EDGE_GAP_M: f64 = 0.15;

/// Adjacency of two planar faces that have no exact edges at all: boundaries within
/// [`TOLERANT_EDGE_GAP_M`] and normals at least 10° apart; convex when each face lies behind the other's
/// plane.
fn tolerant_edge(model: &ObjectModel, a: &ModelFace, b: &ModelFace) -> Option<Convexity> {
    let has_edges = |id: u16| model.relations.edges.iter().any(|e| e.faces.contains(&id));
    if has_edges(a.face_id) || has_edges(b.face_id) {
        return None;
    }
    let (
        ModelFaceKind::Plane {
            normal: na,
            offset_m: da,
        },
        ModelFaceKind::Plane {
            normal: nb,
            offset_m: db,
        },
    ) = (&a.kind, &b.kind)
    else {
        return None;
    };
    if angle(na, nb) < 10f64.to_radians() {
        return None;
    }
    let dense = |f: &ModelFace| -> Vec<Point3<f64>> {
        let n = f.samples.len();
        (0..n)
            .flat_map(|i| {
                let (p, q) = (f.samples[i], f.samples[(i + 1) % n]);
                (0..4).map(move |k| p + (q - p) * (f64::from(k) / 4.0))
            })
            .collect()
    };
    let (sa, sb) = (dense(a), dense(b));
    let gap = sa
        .iter()
        .flat_map(|p| sb.iter().map(move |q| (p - q).norm()))
        .fold(f64::INFINITY, f64::min);
    if gap > TOLERANT_EDGE_GAP_M {
        return None;
    }
    let behind_b = na.dot(&b.centroid.coords) - da;
    let behind_a = nb.dot(&a.centroid.coords) - db;
    Some(if behind_a < 0.0 && behind_b < 0.0 {
        Convexity::Convex
    } else {
        Convexity::Concave
    })
}

/// The group generated by `generators` (identity first), by closing under products; capped at 120
/// elements (more than any finite rotation group of a rigid body needs except the icosahedral).
pub fn close_group(generators: &[UnitQuaternion<f64>]) -> Vec<UnitQuaternion<f64>> {
    let mut group = vec![UnitQuaternion::identity()];
    let known = |g: &Vec<UnitQuaternion<f64>>, q: &UnitQuaternion<f64>| {
        g.iter().any(|h| h.angle_to(q) < 1e-6)
    };
    for q in generators {
        if !known(&group, q) {
            group.push(*q);
        }
    }
    let mut changed = true;
    while changed && group.len() < 120 {
        changed = false;
        let snapshot = group.clone();
        for a in &snapshot {
            for b in &snapshot {
                let p = a * b;
                if !known(&group, &p) && group.len() < 120 {
                    group.push(p);
                    changed = true;
                }
            }
        }
    }
    group
}

/// Angle between the directions of two faces (see [`FacePair::angle_rad`]).
pub fn direction_angle(a: &ModelFaceKind, b: &ModelFaceKind) -> f64 {
    match (a, b) {
        (ModelFaceKind::Plane { normal: n, .. }, ModelFaceKind::Plane { normal: m, .. }) => {
            angle(n, m)
        }
        (ModelFaceKind::Plane { normal: n, .. }, ModelFaceKind::Cylinder { axis, .. })
        | (ModelFaceKind::Cylinder { axis, .. }, ModelFaceKind::Plane { normal: n, .. }) => {
            folded_angle(n, axis)
        }
        (ModelFaceKind::Cylinder { axis: a, .. }, ModelFaceKind::Cylinder { axis: b, .. }) => {
            folded_angle(a, b)
        }
        _ => f64::NAN,
    }
}

/// Angle between two unit vectors [rad], robust near 0 and pi.
pub fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Angle between two lines (directions up to sign), in [0, pi/2].
pub fn folded_angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b).abs())
}

/// Two unit vectors completing `a` to an orthonormal basis.
pub fn basis(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = a.cross(&helper).normalize();
    let v = a.cross(&u);
    (u, v)
}

fn polygon_centroid(poly: &[Point3<f64>], normal: &Vector3<f64>) -> Point3<f64> {
    // Area centroid by fanning from the first vertex with signed areas (exact for any simple polygon).
    let mut acc = Vector3::zeros();
    let mut total = 0.0;
    if let Some(o) = poly.first() {
        for k in 1..poly.len().saturating_sub(1) {
            let (b, c) = (poly[k], poly[k + 1]);
            let w = normal.dot(&(b - o).cross(&(c - o)));
            acc += (o.coords + b.coords + c.coords) / 3.0 * w;
            total += w;
        }
    }
    if total.abs() > 1e-12 {
        Point3::from(acc / total)
    } else {
        let n = poly.len().max(1) as f64;
        Point3::from(poly.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n)
    }
}

fn rms_distance(poly: &[Point3<f64>], c: &Point3<f64>) -> f64 {
    if poly.is_empty() {
        return 0.0;
    }
    (poly.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / poly.len() as f64 / 2.0).sqrt()
}
