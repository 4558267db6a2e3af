//! Object models: parts, derived faces, triangulation. See the crate documentation for the file format.

use crate::error::ModelError;
use crate::geometry::{
    circle_segments, ear_clip, is_simple_2d, newell, plane_basis, signed_area_2d,
};
use crate::relations::Relations;
use crate::spec::{ModelSpec, PartSpec, RotationSpec};
use nalgebra::{Isometry3, Point2, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Number of vertices of the polygon that describes a circular cap face (its `area_m2` is exact).
pub const CAP_POLYGON_VERTICES: usize = 64;

/// The shape of a part, in the part frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Box centred on the part origin, full edge lengths \[m\].
    Box {
        /// Edge lengths along part x, y, z \[m\].
        size_m: Vector3<f64>,
    },
    /// Right circular cylinder centred on the origin, axis along part z.
    Cylinder {
        /// Radius \[m\].
        radius_m: f64,
        /// Length \[m\].
        length_m: f64,
        /// Whether the two end caps are surfaces.
        caps: bool,
    },
    /// Zero-thickness, two-sided planar polygon in the part xy plane (counter-clockwise from +z).
    Plate {
        /// Vertices \[m\].
        vertices: Vec<Point2<f64>>,
    },
    /// Sphere centred on the part origin.
    Sphere {
        /// Radius \[m\].
        radius_m: f64,
    },
    /// Triangle mesh loaded from an STL or OBJ file.
    Mesh {
        /// The file as resolved.
        file: PathBuf,
        /// Scale from file units to metres.
        scale: f64,
        /// Triangles in the part frame \[m\], already scaled.
        triangles: Vec<[Point3<f64>; 3]>,
    },
}

/// One part of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Part name.
    pub name: String,
    /// Pose of the part frame in the body frame.
    pub body_from_part: Isometry3<f64>,
    /// Diffuse reflectivity at 820 nm, 0..1.
    pub reflectivity: f64,
    /// Geometry.
    pub shape: Shape,
}

/// The geometric kind of a face, in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub enum FaceKind {
    /// Planar face: points x with `normal · x = offset_m`, bounded by `polygon`
    /// (counter-clockwise about the outward `normal`). For a circular cap the polygon is a regular
    /// [`CAP_POLYGON_VERTICES`]-gon; for a mesh face it is the outer boundary loop.
    Plane {
        /// Outward unit normal.
        normal: Unit<Vector3<f64>>,
        /// Plane offset along the normal \[m\].
        offset_m: f64,
        /// Boundary polygon \[m\].
        polygon: Vec<Point3<f64>>,
    },
    /// Lateral surface of a right circular cylinder.
    Cylinder {
        /// Unit axis.
        axis: Unit<Vector3<f64>>,
        /// Centre of the axis segment \[m\].
        center: Point3<f64>,
        /// Radius \[m\].
        radius_m: f64,
        /// Length along the axis \[m\].
        length_m: f64,
    },
    /// Sphere.
    Sphere {
        /// Centre \[m\].
        center: Point3<f64>,
        /// Radius \[m\].
        radius_m: f64,
    },
}

/// How a face is triangulated (private detail kept beside the public description).
#[derive(Debug, Clone, PartialEq)]
enum FaceSource {
    /// Convex or simple polygon: ear clipping of `FaceKind::Plane::polygon`.
    Polygon,
    /// Circular cap of a cylinder: same ring as the cylinder side.
    Cap { radius_m: f64, part_z: f64 },
    /// Cylinder side.
    CylinderSide,
    /// Sphere.
    Sphere,
    /// Explicit triangles (mesh faces), body frame.
    Triangles(Vec<[Point3<f64>; 3]>),
}

/// A surface of the model, numbered for the label image.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Model-unique id, from 1 (0 is "no face" in label images).
    pub face_id: u16,
    /// Name, `<part>.<face>` (e.g. `bus.+x`, `boom.side`, `array.face`, `hull.f3`).
    pub name: String,
    /// Geometry.
    pub kind: FaceKind,
    /// Area \[m²\] (closed form for primitives, sum of triangles for meshes).
    pub area_m2: f64,
    /// Diffuse reflectivity at 820 nm.
    pub reflectivity: f64,
    /// Index into [`ObjectModel::parts`].
    pub part_index: usize,
    /// True for plates, which reflect from both sides.
    pub two_sided: bool,
    source: FaceSource,
}

/// A retro-reflector of a cooperative target.
#[derive(Debug, Clone, PartialEq)]
pub struct RetroReflector {
    /// Name.
    pub name: String,
    /// Centre in the body frame \[m\].
    pub position: Point3<f64>,
    /// Aperture radius \[m\].
    pub radius_m: f64,
    /// Return relative to a white Lambertian surface at normal incidence.
    pub gain: f64,
}

/// Triangles of a model for ray casting, body frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertices \[m\].
    pub vertices: Vec<Point3<f64>>,
    /// Triangles, counter-clockwise about the outward normal.
    pub triangles: Vec<[u32; 3]>,
    /// `face_id` of each triangle.
    pub face_of_triangle: Vec<u16>,
}

impl TriangleMesh {
    /// Area of triangle `t` \[m²\].
    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t];
        let (a, b, c) = (
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        );
        0.5 * (b - a).cross(&(c - a)).norm()
    }

    /// Total area of the triangles belonging to `face_id` \[m²\].
    pub fn face_area(&self, face_id: u16) -> f64 {
        (0..self.triangles.len())
            .filter(|&t| self.face_of_triangle[t] == face_id)
            .map(|t| self.triangle_area(t))
            .sum()
    }

    fn push_tri(&mut self, a: Point3<f64>, b: Point3<f64>, c: Point3<f64>, face_id: u16) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&[a, b, c]);
        self.triangles.push([base, base + 1, base + 2]);
        self.face_of_triangle.push(face_id);
    }
}

/// An object model: parts, faces, feature points, symmetry, retro-reflectors and derived relations.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectModel {
    /// Unique id.
    pub id: String,
    /// Free text.
    pub description: String,
    /// The file it was loaded from (empty for models built from a string).
    pub source: PathBuf,
    /// Parts in file order.
    pub parts: Vec<Part>,
    /// Faces; `faces[k].face_id == k + 1`.
    pub faces: Vec<Face>,
    /// Named feature points in the body frame \[m\].
    pub feature_points: BTreeMap<String, Point3<f64>>,
    /// Rotations under which the model looks identical; the identity is always first.
    pub symmetry: Vec<UnitQuaternion<f64>>,
    /// Retro-reflectors (empty for an uncooperative target).
    pub retro_reflectors: Vec<RetroReflector>,
    /// Edges, vertices and adjacency derived from the faces.
    pub relations: Relations,
}

fn finite3(path: &Path, field: &str, v: [f64; 3]) -> Result<(), ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(
            path,
            field,
            format!("{v:?}"),
            "every component must be finite",
        ))
    }
}

fn invalid(path: &Path, field: &str, value: String, reason: &str) -> ModelError {
    ModelError::InvalidValue {
        path: path.to_path_buf(),
        field: field.to_string(),
        value,
        reason: reason.to_string(),
    }
}

fn positive(path: &Path, field: &str, v: f64) -> Result<f64, ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(
            path,
            field,
            format!("{v}"),
            "must be a finite number > 0",
        ))
    }
}

fn rotation_from_spec(
    path: &Path,
    field: &str,
    r: &RotationSpec,
) -> Result<UnitQuaternion<f64>, ModelError> {
    match (r.rpy, r.axis, r.angle_rad) {
        (Some(rpy), None, None) => {
            finite3(path, &format!("{field}.rpy"), rpy)?;
            Ok(UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]))
        }
        (None, Some(axis), Some(angle)) => {
            finite3(path, &format!("{field}.axis"), axis)?;
            if !angle.is_finite() {
                return Err(invalid(
                    path,
                    &format!("{field}.angle_rad"),
                    format!("{angle}"),
                    "must be finite",
                ));
            }
            let a = Vector3::from(axis);
            let Some(u) = Unit::try_new(a, 1e-12) else {
                return Err(invalid(
                    path,
                    &format!("{field}.axis"),
                    format!("{axis:?}"),
                    "must be a non-zero vector",
                ));
            };
            Ok(UnitQuaternion::from_axis_angle(&u, angle))
        }
        _ => Err(invalid(
            path,
            field,
            format!("{r:?}"),
            "give either `rpy: [r, p, y]` or both `axis: [x, y, z]` and `angle_rad`",
        )),
    }
}

impl ObjectModel {
    /// Load a model from a YAML file (mesh files are resolved relative to its directory).
    pub fn from_yaml_file(path: impl AsRef<Path>) -> Result<ObjectModel, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_yaml_str(&text, path, &dir)
    }

    /// Parse a model from YAML text; `path` is used in error messages, `mesh_dir` resolves mesh files.
    pub fn from_yaml_str(
        text: &str,
        path: &Path,
        mesh_dir: &Path,
    ) -> Result<ObjectModel, ModelError> {
        let spec: ModelSpec = serde_yaml_ng::from_str(text).map_err(|e| ModelError::Yaml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_spec(spec, path, mesh_dir)
    }

    fn from_spec(spec: ModelSpec, path: &Path, mesh_dir: &Path) -> Result<ObjectModel, ModelError> {
        if spec.id.trim().is_empty() {
            return Err(invalid(
                path,
                "id",
                format!("{:?}", spec.id),
                "must be a non-empty string",
            ));
        }
        if spec.parts.is_empty() {
            return Err(invalid(
                path,
                "parts",
                "[]".into(),
                "a model needs at least one part",
            ));
        }
        let mut parts = Vec::with_capacity(spec.parts.len());
        for (k, p) in spec.parts.iter().enumerate() {
            if spec.parts[..k].iter().any(|q| q.name == p.name) {
                return Err(invalid(
                    path,
                    &format!("parts[{k}].name"),
                    p.name.clone(),
                    "part names must be unique",
                ));
            }
            parts.push(build_part(path, mesh_dir, k, p)?);
        }
        let mut feature_points = BTreeMap::new();
        for (name, xyz) in &spec.feature_points {
            finite3(path, &format!("feature_points.{name}"), *xyz)?;
            feature_points.insert(name.clone(), Point3::from(*xyz));
        }
        let mut symmetry = vec![UnitQuaternion::identity()];
        for (k, r) in spec.symmetry.iter().enumerate() {
            symmetry.push(rotation_from_spec(path, &format!("symmetry[{k}]"), r)?);
        }
        let mut retro_reflectors = Vec::new();
        for (k, r) in spec.retro_reflectors.iter().enumerate() {
            finite3(path, &format!("retro_reflectors[{k}].xyz"), r.xyz)?;
            retro_reflectors.push(RetroReflector {
                name: r.name.clone(),
                position: Point3::from(r.xyz),
                radius_m: positive(path, &format!("retro_reflectors[{k}].radius_m"), r.radius_m)?,
                gain: positive(path, &format!("retro_reflectors[{k}].gain"), r.gain)?,
            });
        }
        let mut faces = Vec::new();
        for (k, part) in parts.iter().enumerate() {
            part_faces(part, k, &mut faces);
        }
        if faces.len() > u16::MAX as usize {
            return Err(ModelError::TooManyFaces {
                path: path.to_path_buf(),
                count: faces.len(),
            });
        }
        for (k, f) in faces.iter_mut().enumerate() {
            f.face_id = (k + 1) as u16;
        }
        let relations = Relations::derive(&faces);
        Ok(ObjectModel {
            id: spec.id,
            description: spec.description,
            source: path.to_path_buf(),
            parts,
            faces,
            feature_points,
            symmetry,
            retro_reflectors,
            relations,
        })
    }

    /// The face with this id (ids start at 1).
    pub fn face(&self, face_id: u16) -> Option<&Face> {
        (face_id as usize)
            .checked_sub(1)
            .and_then(|k| self.faces.get(k))
    }

    /// Total surface area \[m²\] (two-sided plates counted once).
    pub fn surface_area_m2(&self) -> f64 {
        self.faces.iter().map(|f| f.area_m2).sum()
    }

    /// Radius of the smallest origin-centred sphere containing every part \[m\] (from the triangulation
    /// at 1 mm chord error).
    pub fn bounding_radius_m(&self) -> f64 {
        self.triangulate(1e-3)
            .vertices
            .iter()
            .map(|v| v.coords.norm())
            .fold(0.0, f64::max)
    }

    /// Triangulate every face for ray casting; curved faces are approximated by inscribed polygons
    /// whose sagitta does not exceed `max_chord_error_m` (a value ≤ 0 or NaN is taken as 1 mm).
    ///
    /// # Returns
    /// A [`TriangleMesh`] in the body frame whose triangles are tagged with their `face_id`.
    pub fn triangulate(&self, max_chord_error_m: f64) -> TriangleMesh {
        let e = if max_chord_error_m > 0.0 {
            max_chord_error_m
        } else {
            1e-3
        };
        let mut mesh = TriangleMesh::default();
        for f in &self.faces {
            let part = &self.parts[f.part_index];
            triangulate_face(f, part, e, &mut mesh);
        }
        mesh
    }
}

fn build_part(path: &Path, mesh_dir: &Path, k: usize, p: &PartSpec) -> Result<Part, ModelError> {
    let field = |s: &str| format!("parts[{k}].{s}");
    finite3(path, &field("xyz"), p.xyz)?;
    finite3(path, &field("rpy"), p.rpy)?;
    if !(p.reflectivity.is_finite() && (0.0..=1.0).contains(&p.reflectivity)) {
        return Err(invalid(
            path,
            &field("reflectivity"),
            format!("{}", p.reflectivity),
            "must be in 0..1",
        ));
    }
    let count = [
        p.box_.is_some(),
        p.cylinder.is_some(),
        p.plate.is_some(),
        p.sphere.is_some(),
        p.mesh.is_some(),
    ]
    .iter()
    .filter(|x| **x)
    .count();
    if count != 1 {
        return Err(invalid(
            path,
            &format!("parts[{k}]"),
            p.name.clone(),
            &format!(
                "exactly one of box, cylinder, plate, sphere, mesh must be given (found {count})"
            ),
        ));
    }
    let shape = if let Some(b) = &p.box_ {
        for (i, s) in b.size.iter().enumerate() {
            positive(path, &format!("parts[{k}].box.size[{i}]"), *s)?;
        }
        Shape::Box {
            size_m: Vector3::from(b.size),
        }
    } else if let Some(c) = &p.cylinder {
        Shape::Cylinder {
            radius_m: positive(path, &field("cylinder.radius"), c.radius)?,
            length_m: positive(path, &field("cylinder.length"), c.length)?,
            caps: c.caps,
        }
    } else if let Some(pl) = &p.plate {
        let f = field("plate.vertices");
        if pl.vertices.len() < 3 {
            return Err(invalid(
                path,
                &f,
                format!("{:?}", pl.vertices),
                "a plate needs at least 3 vertices",
            ));
        }
        if pl.vertices.iter().flatten().any(|x| !x.is_finite()) {
            return Err(invalid(
                path,
                &f,
                format!("{:?}", pl.vertices),
                "every coordinate must be finite",
            ));
        }
        let vertices: Vec<Point2<f64>> = pl
            .vertices
            .iter()
            .map(|v| Point2::new(v[0], v[1]))
            .collect();
        if signed_area_2d(&vertices).abs() < 1e-12 {
            return Err(invalid(
                path,
                &f,
                format!("{:?}", pl.vertices),
                "the polygon has zero area",
            ));
        }
        if !is_simple_2d(&vertices) {
            return Err(invalid(
                path,
                &f,
                format!("{:?}", pl.vertices),
                "the polygon must be simple (no self-intersection, no repeated vertex)",
            ));
        }
        Shape::Plate { vertices }
    } else if let Some(s) = &p.sphere {
        Shape::Sphere {
            radius_m: positive(path, &field("sphere.radius"), s.radius)?,
        }
    } else if let Some(m) = &p.mesh {
        let scale = positive(path, &field("mesh.scale"), m.scale)?;
        let file = mesh_dir.join(&m.file);
        let triangles =
            crate::mesh::load_triangles(&file, scale).map_err(|message| ModelError::Mesh {
                path: path.to_path_buf(),
                field: field("mesh.file"),
                mesh: file.clone(),
                message,
            })?;
        Shape::Mesh {
            file,
            scale,
            triangles,
        }
    } else {
        unreachable!("count == 1 checked above")
    };
    Ok(Part {
        name: p.name.clone(),
        body_from_part: Isometry3::from_parts(
            Translation3::from(Vector3::from(p.xyz)),
            UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
        ),
        reflectivity: p.reflectivity,
        shape,
    })
}

fn plane_face(
    part: &Part,
    k: usize,
    name: String,
    poly_part: &[Point3<f64>],
    two_sided: bool,
    area: Option<f64>,
    source: FaceSource,
) -> Face {
    let poly: Vec<Point3<f64>> = poly_part.iter().map(|p| part.body_from_part * p).collect();
    let nn = newell(&poly);
    let normal = Unit::new_normalize(nn);
    let centroid = poly.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / poly.len() as f64;
    Face {
        face_id: 0,
        name,
        kind: FaceKind::Plane {
            normal,
            offset_m: normal.dot(&centroid),
            polygon: poly,
        },
        area_m2: area.unwrap_or(0.5 * nn.norm()),
        reflectivity: part.reflectivity,
        part_index: k,
        two_sided,
        source,
    }
}

fn box_corner_polygon(h: &Vector3<f64>, axis: usize, sign: f64) -> Vec<Point3<f64>> {
    let (mut u, mut v) = ((axis + 1) % 3, (axis + 2) % 3);
    if sign < 0.0 {
        std::mem::swap(&mut u, &mut v);
    }
    let mut out = Vec::with_capacity(4);
    for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let mut p = Vector3::zeros();
        p[axis] = sign * h[axis];
        p[u] = su * h[u];
        p[v] = sv * h[v];
        out.push(Point3::from(p));
    }
    out
}

fn circle_ring(radius: f64, z: f64, n: usize) -> Vec<Point3<f64>> {
    (0..n)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / n as f64;
            Point3::new(radius * a.cos(), radius * a.sin(), z)
        })
        .collect()
}

fn part_faces(part: &Part, k: usize, faces: &mut Vec<Face>) {
    match &part.shape {
        Shape::Box { size_m } => {
            let h = size_m * 0.5;
            for axis in 0..3 {
                for sign in [1.0, -1.0] {
                    let label = format!(
                        "{}.{}{}",
                        part.name,
                        if sign > 0.0 { '+' } else { '-' },
                        ['x', 'y', 'z'][axis]
                    );
                    let poly = box_corner_polygon(&h, axis, sign);
                    let area = size_m[(axis + 1) % 3] * size_m[(axis + 2) % 3];
                    faces.push(plane_face(
                        part,
                        k,
                        label,
                        &poly,
                        false,
                        Some(area),
                        FaceSource::Polygon,
                    ));
                }
            }
        }
        Shape::Cylinder {
            radius_m,
            length_m,
            caps,
        } => {
            let axis = Unit::new_normalize(part.body_from_part.rotation * Vector3::z());
            faces.push(Face {
                face_id: 0,
                name: format!("{}.side", part.name),
                kind: FaceKind::Cylinder {
                    axis,
                    center: part.body_from_part * Point3::origin(),
                    radius_m: *radius_m,
                    length_m: *length_m,
                },
                area_m2: 2.0 * PI * radius_m * length_m,
                reflectivity: part.reflectivity,
                part_index: k,
                two_sided: !caps,
                source: FaceSource::CylinderSide,
            });
            if *caps {
                for sign in [1.0, -1.0] {
                    let z = sign * length_m * 0.5;
                    let mut ring = circle_ring(*radius_m, z, CAP_POLYGON_VERTICES);
                    if sign < 0.0 {
                        ring.reverse();
                    }
                    let label = format!("{}.{}z", part.name, if sign > 0.0 { '+' } else { '-' });
                    faces.push(plane_face(
                        part,
                        k,
                        label,
                        &ring,
                        false,
                        Some(PI * radius_m * radius_m),
                        FaceSource::Cap {
                            radius_m: *radius_m,
                            part_z: z,
                        },
                    ));
                }
            }
        }
        Shape::Plate { vertices } => {
            let poly: Vec<Point3<f64>> = vertices
                .iter()
                .map(|v| Point3::new(v.x, v.y, 0.0))
                .collect();
            let area = signed_area_2d(vertices).abs();
            faces.push(plane_face(
                part,
                k,
                format!("{}.face", part.name),
                &poly,
                true,
                Some(area),
                FaceSource::Polygon,
            ));
        }
        Shape::Sphere { radius_m } => faces.push(Face {
            face_id: 0,
            name: format!("{}.surface", part.name),
            kind: FaceKind::Sphere {
                center: part.body_from_part * Point3::origin(),
                radius_m: *radius_m,
            },
            area_m2: 4.0 * PI * radius_m * radius_m,
            reflectivity: part.reflectivity,
            part_index: k,
            two_sided: false,
            source: FaceSource::Sphere,
        }),
        Shape::Mesh { triangles, .. } => {
            let body: Vec<[Point3<f64>; 3]> = triangles
                .iter()
                .map(|t| {
                    [
                        part.body_from_part * t[0],
                        part.body_from_part * t[1],
                        part.body_from_part * t[2],
                    ]
                })
                .collect();
            for (g, group) in crate::mesh::group_coplanar(&body).into_iter().enumerate() {
                faces.push(Face {
                    face_id: 0,
                    name: format!("{}.f{g}", part.name),
                    kind: FaceKind::Plane {
                        normal: group.normal,
                        offset_m: group.offset_m,
                        polygon: group.boundary,
                    },
                    area_m2: group.area_m2,
                    reflectivity: part.reflectivity,
                    part_index: k,
                    two_sided: false,
                    source: FaceSource::Triangles(group.triangles),
                });
            }
        }
    }
}

fn triangulate_face(f: &Face, part: &Part, e: f64, mesh: &mut TriangleMesh) {
    let id = f.face_id;
    let tf = &part.body_from_part;
    match (&f.source, &f.kind, &part.shape) {
        (
            FaceSource::Polygon,
            FaceKind::Plane {
                normal, polygon, ..
            },
            _,
        ) => {
            let (u, v) = plane_basis(normal);
            let p2: Vec<Point2<f64>> = polygon
                .iter()
                .map(|p| Point2::new(p.coords.dot(&u), p.coords.dot(&v)))
                .collect();
            for t in ear_clip(&p2) {
                mesh.push_tri(polygon[t[0]], polygon[t[1]], polygon[t[2]], id);
            }
        }
        (FaceSource::Cap { radius_m, part_z }, _, _) => {
            let n = circle_segments(*radius_m, e);
            let ring = circle_ring(*radius_m, *part_z, n);
            let c = tf * Point3::new(0.0, 0.0, *part_z);
            for i in 0..n {
                let (a, b) = (tf * ring[i], tf * ring[(i + 1) % n]);
                if *part_z > 0.0 {
                    mesh.push_tri(c, a, b, id);
                } else {
                    mesh.push_tri(c, b, a, id);
                }
            }
        }
        (
            FaceSource::CylinderSide,
            _,
            Shape::Cylinder {
                radius_m, length_m, ..
            },
        ) => {
            let n = circle_segments(*radius_m, e);
            let top = circle_ring(*radius_m, length_m * 0.5, n);
            let bot = circle_ring(*radius_m, -length_m * 0.5, n);
            for i in 0..n {
                let j = (i + 1) % n;
                let (b0, b1, t0, t1) = (tf * bot[i], tf * bot[j], tf * top[i], tf * top[j]);
                mesh.push_tri(b0, b1, t1, id);
                mesh.push_tri(b0, t1, t0, id);
            }
        }
        (FaceSource::Sphere, _, Shape::Sphere { radius_m }) => {
            let n_lon = circle_segments(*radius_m, e);
            let n_lat = (n_lon / 2).max(4);
            let r = *radius_m;
            let pt = |ilat: usize, ilon: usize| {
                let th = PI * ilat as f64 / n_lat as f64; // from +z pole
                let ph = 2.0 * PI * ilon as f64 / n_lon as f64;
                tf * Point3::new(
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * th.cos(),
                )
            };
            for ilat in 0..n_lat {
                for ilon in 0..n_lon {
                    let (a, b, c, d) = (
                        pt(ilat, ilon),
                        pt(ilat + 1, ilon),
                        pt(ilat + 1, ilon + 1),
                        pt(ilat, ilon + 1),
                    );
                    if ilat != 0 {
                        mesh.push_tri(a, b, d, id);
                    }
                    if ilat != n_lat - 1 {
                        mesh.push_tri(b, c, d, id);
                    }
                }
            }
        }
        (FaceSource::Triangles(tris), _, _) => {
            for t in tris {
                mesh.push_tri(t[0], t[1], t[2], id);
            }
        }
        _ => {}
    }
}

/// Rotation helper for callers: body rotation from roll, pitch, yaw \[rad\] (URDF convention).
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(roll, pitch, yaw)
}
