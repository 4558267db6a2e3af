//! Relations between faces for the matcher (VISTA phase 3 of the paper: surfaces, the edges and vertices
//! where they meet, and their adjacency).
//!
//! * An **edge** joins two faces along a shared boundary: a line segment between two planar faces (a
//!   polygon side of one face that lies in the other face's plane and inside its polygon), or a circle
//!   between a cylinder side and its own cap or a planar face its end stands on.
//! * The **dihedral angle** is the angle between the two surfaces measured through the material:
//!   π/2 on a box edge (convex), 3π/2 where a box stands on a larger face (concave).
//! * A **vertex** is a point where edges of at least three distinct faces meet.

use crate::geometry::{plane_basis, point_in_polygon_2d};
use crate::model::{Face, FaceKind};
use nalgebra::{Point2, Point3, Unit, Vector3};
use std::f64::consts::PI;

/// Geometric tolerance of the relation derivation \[m\].
pub const RELATION_TOLERANCE_M: f64 = 1e-5;

/// Whether an edge bulges outwards or is a crease inwards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convexity {
    /// Material angle < π (box edge).
    Convex,
    /// Material angle > π (a part standing on another).
    Concave,
}

/// Shape of an edge.
#[derive(Debug, Clone, PartialEq)]
pub enum EdgeGeometry {
    /// Straight segment \[m\].
    Line {
        /// One end.
        a: Point3<f64>,
        /// Other end.
        b: Point3<f64>,
    },
    /// Full circle.
    Circle {
        /// Centre \[m\].
        center: Point3<f64>,
        /// Normal of the circle's plane.
        axis: Unit<Vector3<f64>>,
        /// Radius \[m\].
        radius_m: f64,
    },
}

/// An edge between two faces.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// The two `face_id`s, smaller first.
    pub faces: [u16; 2],
    /// Geometry.
    pub geometry: EdgeGeometry,
    /// Length \[m\].
    pub length_m: f64,
    /// Angle between the surfaces through the material \[rad\], in (0, 2π).
    pub dihedral_angle_rad: f64,
    /// Convex or concave.
    pub convexity: Convexity,
}

/// A point where at least three faces meet.
#[derive(Debug, Clone, PartialEq)]
pub struct Vertex {
    /// Position \[m\].
    pub position: Point3<f64>,
    /// `face_id`s meeting here, ascending.
    pub faces: Vec<u16>,
}

/// Derived relations of a model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Relations {
    /// Edges.
    pub edges: Vec<Edge>,
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// `adjacency[face_id - 1]`: ids of the faces sharing an edge with it, ascending.
    pub adjacency: Vec<Vec<u16>>,
}

impl Relations {
    /// Whether faces `a` and `b` share an edge.
    pub fn adjacent(&self, a: u16, b: u16) -> bool {
        (a as usize)
            .checked_sub(1)
            .and_then(|k| self.adjacency.get(k))
            .is_some_and(|l| l.binary_search(&b).is_ok())
    }

    /// The edge between faces `a` and `b`, if any.
    pub fn edge_between(&self, a: u16, b: u16) -> Option<&Edge> {
        let key = [a.min(b), a.max(b)];
        self.edges.iter().find(|e| e.faces == key)
    }

    /// Derive edges, vertices and adjacency from faces.
    pub fn derive(faces: &[Face]) -> Relations {
        let mut edges: Vec<Edge> = Vec::new();
        let planes: Vec<(usize, PlaneView)> = faces
            .iter()
            .enumerate()
            .filter_map(|(k, f)| PlaneView::new(f).map(|p| (k, p)))
            .collect();
        for (ia, (ka, pa)) in planes.iter().enumerate() {
            for (kb, pb) in planes.iter().skip(ia + 1) {
                if pa.normal.dot(&pb.normal).abs() > (1.0f64.to_radians()).cos() {
                    continue;
                }
                let mut best: Option<(Point3<f64>, Point3<f64>)> = None;
                for (x, y) in [(pa, pb), (pb, pa)] {
                    for seg in x.segments() {
                        if let Some(s) = y.clip_in_plane(seg) {
                            let better =
                                best.is_none_or(|b| (b.1 - b.0).norm() < (s.1 - s.0).norm());
                            if better {
                                best = Some(s);
                            }
                        }
                    }
                }
                if let Some(e) = best.and_then(|(a, b)| line_edge(faces, *ka, pa, *kb, pb, a, b)) {
                    edges.push(e);
                }
            }
        }
        circle_edges(faces, &planes, &mut edges);
        edges.sort_by_key(|e| e.faces);
        let vertices = derive_vertices(&edges);
        let mut adjacency = vec![Vec::new(); faces.len()];
        for e in &edges {
            let [a, b] = e.faces;
            adjacency[a as usize - 1].push(b);
            adjacency[b as usize - 1].push(a);
        }
        for l in &mut adjacency {
            l.sort_unstable();
            l.dedup();
        }
        Relations {
            edges,
            vertices,
            adjacency,
        }
    }
}

struct PlaneView {
    normal: Vector3<f64>,
    offset: f64,
    poly: Vec<Point3<f64>>,
    poly2: Vec<Point2<f64>>,
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl PlaneView {
    fn new(f: &Face) -> Option<PlaneView> {
        let FaceKind::Plane {
            normal,
            offset_m,
            polygon,
        } = &f.kind
        else {
            return None;
        };
        if polygon.len() < 3 {
            return None;
        }
        let (u, v) = plane_basis(normal);
        Some(PlaneView {
            normal: normal.into_inner(),
            offset: *offset_m,
            poly2: polygon
                .iter()
                .map(|p| Point2::new(p.coords.dot(&u), p.coords.dot(&v)))
                .collect(),
            poly: polygon.clone(),
            u,
            v,
        })
    }
    fn to2(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(p.coords.dot(&self.u), p.coords.dot(&self.v))
    }
    fn contains(&self, p: &Point3<f64>) -> bool {
        (self.normal.dot(&p.coords) - self.offset).abs() <= RELATION_TOLERANCE_M
            && point_in_polygon_2d(self.to2(p), &self.poly2, RELATION_TOLERANCE_M)
    }
    fn segments(&self) -> impl Iterator<Item = (Point3<f64>, Point3<f64>)> + '_ {
        let n = self.poly.len();
        (0..n).map(move |i| (self.poly[i], self.poly[(i + 1) % n]))
    }
    /// The longest part of segment `seg` (which must lie in this plane) inside the polygon.
    fn clip_in_plane(&self, seg: (Point3<f64>, Point3<f64>)) -> Option<(Point3<f64>, Point3<f64>)> {
        let (p, q) = seg;
        let tol = RELATION_TOLERANCE_M;
        if (self.normal.dot(&p.coords) - self.offset).abs() > tol
            || (self.normal.dot(&q.coords) - self.offset).abs() > tol
        {
            return None;
        }
        let len = (q - p).norm();
        if len <= tol {
            return None;
        }
        // Split parameters where the segment crosses polygon sides.
        let (a2, b2) = (self.to2(&p), self.to2(&q));
        let mut ts = vec![0.0, 1.0];
        let n = self.poly2.len();
        let d = b2 - a2;
        for i in 0..n {
            let (c, e) = (self.poly2[i], self.poly2[(i + 1) % n]);
            let s = e - c;
            let den = d.x * s.y - d.y * s.x;
            if den.abs() < 1e-15 {
                // Parallel: add the projections of the side's ends (collinear overlap bounds).
                for w in [c, e] {
                    let t = (w - a2).dot(&d) / d.norm_squared();
                    if (0.0..=1.0).contains(&t) {
                        ts.push(t);
                    }
                }
                continue;
            }
            let w = c - a2;
            let t = (w.x * s.y - w.y * s.x) / den;
            let r = (w.x * d.y - w.y * d.x) / den;
            if (0.0..=1.0).contains(&t) && (-1e-12..=1.0 + 1e-12).contains(&r) {
                ts.push(t);
            }
        }
        ts.sort_by(f64::total_cmp);
        let mut best: Option<(f64, f64)> = None;
        let mut cur: Option<(f64, f64)> = None;
        for w in ts.windows(2) {
            let (t0, t1) = (w[0], w[1]);
            if t1 - t0 < 1e-12 {
                continue;
            }
            let mid = p + (q - p) * (0.5 * (t0 + t1));
            if self.contains(&mid) {
                cur = Some(match cur {
                    Some((s, _)) => (s, t1),
                    None => (t0, t1),
                });
            } else {
                cur = None;
            }
            if let Some(c) = cur
                && best.is_none_or(|b| b.1 - b.0 < c.1 - c.0)
            {
                best = Some(c);
            }
        }
        let (t0, t1) = best?;
        if (t1 - t0) * len <= 10.0 * tol {
            return None;
        }
        Some((p + (q - p) * t0, p + (q - p) * t1))
    }
}

/// In-plane direction from the edge midpoint into the face (perpendicular to the edge), preferring the
/// side in front of `other_normal` when the edge runs through the face's interior.
fn into_face(
    p: &PlaneView,
    m: &Point3<f64>,
    dir: &Vector3<f64>,
    other_normal: &Vector3<f64>,
    len: f64,
) -> Option<Vector3<f64>> {
    let w = p.normal.cross(dir).normalize();
    let delta = (1e-3 * len).clamp(10.0 * RELATION_TOLERANCE_M, 1e-3);
    let plus = p.contains(&(m + w * delta)) && !on_boundary(p, &(m + w * delta));
    let minus = p.contains(&(m - w * delta)) && !on_boundary(p, &(m - w * delta));
    match (plus, minus) {
        (true, false) => Some(w),
        (false, true) => Some(-w),
        (true, true) => Some(if other_normal.dot(&w) > 0.0 { w } else { -w }),
        (false, false) => None,
    }
}

fn on_boundary(p: &PlaneView, x: &Point3<f64>) -> bool {
    let x2 = p.to2(x);
    let n = p.poly2.len();
    (0..n).any(|i| {
        crate::geometry::dist_point_segment_2d(x2, p.poly2[i], p.poly2[(i + 1) % n])
            <= RELATION_TOLERANCE_M * 0.5
    })
}

fn line_edge(
    faces: &[Face],
    ka: usize,
    pa: &PlaneView,
    kb: usize,
    pb: &PlaneView,
    a: Point3<f64>,
    b: Point3<f64>,
) -> Option<Edge> {
    let len = (b - a).norm();
    let dir = (b - a) / len;
    let m = a + (b - a) * 0.5;
    let ta = into_face(pa, &m, &dir, &pb.normal, len)?;
    let tb = into_face(pb, &m, &dir, &pa.normal, len)?;
    // Convex: each face runs away behind the other's plane. (For a two-sided plate the normal is the
    // side its vertices wind counter-clockwise around; the classification is relative to that side.)
    let convex = pa.normal.dot(&tb) < 0.0 && pb.normal.dot(&ta) < 0.0;
    let open = ta.dot(&tb).clamp(-1.0, 1.0).acos();
    let (dihedral, convexity) = if convex {
        (open, Convexity::Convex)
    } else {
        (2.0 * PI - open, Convexity::Concave)
    };
    let (ia, ib) = (faces[ka].face_id, faces[kb].face_id);
    Some(Edge {
        faces: [ia.min(ib), ia.max(ib)],
        geometry: EdgeGeometry::Line { a, b },
        length_m: len,
        dihedral_angle_rad: dihedral,
        convexity,
    })
}

fn circle_edges(faces: &[Face], planes: &[(usize, PlaneView)], edges: &mut Vec<Edge>) {
    for (k, f) in faces.iter().enumerate() {
        let FaceKind::Cylinder {
            axis,
            center,
            radius_m,
            length_m,
        } = &f.kind
        else {
            continue;
        };
        for sign in [1.0, -1.0] {
            let end = center + axis.into_inner() * (sign * length_m * 0.5);
            let outward = axis.into_inner() * sign;
            for (kp, p) in planes {
                if *kp == k {
                    continue;
                }
                if (p.normal.dot(&end.coords) - p.offset).abs() > RELATION_TOLERANCE_M
                    || p.normal.dot(&outward).abs() < (1.0f64.to_radians()).cos()
                    || !p.contains(&end)
                {
                    continue;
                }
                let own_cap = faces[*kp].part_index == f.part_index;
                // Own cap: normal along the outward axis, convex π/2. A plane the cylinder stands on:
                // its normal points into the cylinder (against the outward end direction), concave 3π/2.
                let (dihedral, convexity) = if p.normal.dot(&outward) > 0.0 {
                    if !own_cap {
                        continue; // a coplanar foreign face facing the same way: no real edge
                    }
                    (0.5 * PI, Convexity::Convex)
                } else {
                    if own_cap {
                        continue;
                    }
                    (1.5 * PI, Convexity::Concave)
                };
                let (ia, ib) = (f.face_id, faces[*kp].face_id);
                edges.push(Edge {
                    faces: [ia.min(ib), ia.max(ib)],
                    geometry: EdgeGeometry::Circle {
                        center: end,
                        axis: *axis,
                        radius_m: *radius_m,
                    },
                    length_m: 2.0 * PI * radius_m,
                    dihedral_angle_rad: dihedral,
                    convexity,
                });
            }
        }
    }
}

fn derive_vertices(edges: &[Edge]) -> Vec<Vertex> {
    let mut out: Vec<Vertex> = Vec::new();
    let tol = 10.0 * RELATION_TOLERANCE_M;
    for e in edges {
        let EdgeGeometry::Line { a, b } = &e.geometry else {
            continue;
        };
        for p in [a, b] {
            match out.iter_mut().find(|v| (v.position - p).norm() <= tol) {
                Some(v) => v.faces.extend_from_slice(&e.faces),
                None => out.push(Vertex {
                    position: *p,
                    faces: e.faces.to_vec(),
                }),
            }
        }
    }
    for v in &mut out {
        v.faces.sort_unstable();
        v.faces.dedup();
    }
    out.retain(|v| v.faces.len() >= 3);
    out
}
