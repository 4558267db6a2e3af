//! Model library tests: shipped models load, areas match closed forms, triangulation matches faces,
//! relations follow the geometry, malformed files fail with errors naming field and value.
#![allow(clippy::unwrap_used)]

use fts_models::{Convexity, EdgeGeometry, FaceKind, ModelError, ModelLibrary, ObjectModel};
use nalgebra::{Point2, Point3, Vector3};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models")
}

fn parse(text: &str) -> Result<ObjectModel, ModelError> {
    ObjectModel::from_yaml_str(text, Path::new("test.yaml"), Path::new("."))
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fts_models_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_shipped_model_loads_with_sequential_face_ids() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    let ids: Vec<&str> = lib.ids().collect();
    for want in [
        "box_satellite",
        "hex_satellite",
        "truss_strut",
        "cubesat_3u",
    ] {
        assert!(ids.contains(&want), "{want} missing from {ids:?}");
    }
    for m in &lib.models {
        assert!(!m.faces.is_empty());
        for (k, f) in m.faces.iter().enumerate() {
            assert_eq!(f.face_id as usize, k + 1, "{}", m.id);
            assert!(
                f.area_m2 > 0.0 && f.area_m2.is_finite(),
                "{} {}",
                m.id,
                f.name
            );
            assert!(
                m.faces.iter().filter(|g| g.name == f.name).count() == 1,
                "duplicate name {}",
                f.name
            );
        }
        assert_eq!(m.relations.adjacency.len(), m.faces.len());
    }
}

/// Distance from a point to a face (planar polygon, cylinder side or sphere).
fn distance_to_face(p: &Point3<f64>, kind: &FaceKind) -> f64 {
    match kind {
        FaceKind::Plane {
            normal,
            offset_m,
            polygon,
        } => {
            let d = normal.dot(&p.coords) - offset_m;
            let q = p - normal.into_inner() * d;
            // Inside test by angle sum.
            let mut ang = 0.0;
            for i in 0..polygon.len() {
                let a = polygon[i] - q;
                let b = polygon[(i + 1) % polygon.len()] - q;
                if a.norm() < 1e-9 || b.norm() < 1e-9 {
                    return d.abs();
                }
                ang += a.cross(&b).dot(normal).atan2(a.dot(&b));
            }
            if ang.abs() > PI {
                d.abs()
            } else {
                // Distance to the boundary.
                (0..polygon.len())
                    .map(|i| {
                        let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
                        let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
                        (p - (a + (b - a) * t)).norm()
                    })
                    .fold(f64::INFINITY, f64::min)
            }
        }
        FaceKind::Cylinder {
            axis,
            center,
            radius_m,
            length_m,
        } => {
            let v = p - center;
            let h = v.dot(axis);
            let r = (v - axis.into_inner() * h).norm();
            let dh = (h.abs() - length_m / 2.0).max(0.0);
            ((r - radius_m).powi(2) + dh * dh).sqrt()
        }
        FaceKind::Sphere { center, radius_m } => ((p - center).norm() - radius_m).abs(),
    }
}

#[test]
fn feature_points_lie_on_the_model_surface() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    for m in &lib.models {
        for (name, p) in &m.feature_points {
            let d = m
                .faces
                .iter()
                .map(|f| distance_to_face(p, &f.kind))
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < 1e-6,
                "{}: feature point {name} is {d} m off the surface",
                m.id
            );
        }
        assert!(
            m.feature_points.contains_key("P1") && m.feature_points.contains_key("P3"),
            "{}",
            m.id
        );
    }
}

#[test]
fn primitive_face_areas_match_closed_forms() {
    let m = parse(
        "id: t\nparts:\n  - {name: b, reflectivity: 0.5, box: {size: [1.0, 2.0, 3.0]}}\n  - {name: c, xyz: [5, 0, 0], reflectivity: 0.5, cylinder: {radius: 0.3, length: 2.0}}\n  - {name: s, xyz: [-5, 0, 0], reflectivity: 0.5, sphere: {radius: 0.7}}\n  - {name: p, xyz: [0, 5, 0], reflectivity: 0.5, plate: {vertices: [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]}}\n",
    )
    .unwrap();
    let area = |n: &str| m.faces.iter().find(|f| f.name == n).unwrap().area_m2;
    assert_eq!(area("b.+x"), 6.0);
    assert_eq!(area("b.-y"), 3.0);
    assert_eq!(area("b.+z"), 2.0);
    assert!((area("c.side") - 2.0 * PI * 0.3 * 2.0).abs() < 1e-12);
    assert!((area("c.+z") - PI * 0.09).abs() < 1e-12);
    assert!((area("s.surface") - 4.0 * PI * 0.49).abs() < 1e-12);
    assert!((area("p.face") - 3.0).abs() < 1e-12);
    assert_eq!(m.faces.len(), 6 + 3 + 1 + 1);
    // The L-shaped plate's polygon normal is the part +z, its offset is 0 (part frame at y = 5).
    let FaceKind::Plane {
        normal, offset_m, ..
    } = &m.faces.iter().find(|f| f.name == "p.face").unwrap().kind
    else {
        panic!()
    };
    assert!((normal.into_inner() - Vector3::z()).norm() < 1e-12 && offset_m.abs() < 1e-12);
}

#[test]
fn triangulated_area_matches_face_area_within_chord_error() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    for e in [1e-2, 1e-3] {
        for m in &lib.models {
            let mesh = m.triangulate(e);
            assert_eq!(mesh.triangles.len(), mesh.face_of_triangle.len());
            for f in &m.faces {
                let a = mesh.face_area(f.face_id);
                let (lo, hi) = match &f.kind {
                    FaceKind::Plane { polygon, .. }
                        if polygon.len() == fts_models::CAP_POLYGON_VERTICES =>
                    {
                        // Circular cap: inscribed n-gon, area deficit ~ 4e/3r.
                        let r = (f.area_m2 / PI).sqrt();
                        (f.area_m2 * (1.0 - 2.0 * e / r), f.area_m2)
                    }
                    FaceKind::Plane { .. } => (f.area_m2 * (1.0 - 1e-9), f.area_m2 * (1.0 + 1e-9)),
                    FaceKind::Cylinder { radius_m, .. } | FaceKind::Sphere { radius_m, .. } => {
                        (f.area_m2 * (1.0 - 2.0 * e / radius_m.max(e)), f.area_m2)
                    }
                };
                assert!(
                    a >= lo && a <= hi * (1.0 + 1e-12),
                    "{} {} e={e}: {a} not in [{lo}, {hi}]",
                    m.id,
                    f.name
                );
            }
            // Every triangle's winding agrees with the outward normal of planar faces.
            for (t, tri) in mesh.triangles.iter().enumerate() {
                let f = m.face(mesh.face_of_triangle[t]).unwrap();
                if let FaceKind::Plane { normal, .. } = &f.kind {
                    let [a, b, c] = tri.map(|i| mesh.vertices[i as usize]);
                    let n = (b - a).cross(&(c - a));
                    if n.norm() > 1e-12 {
                        assert!(n.normalize().dot(normal) > 0.999, "{} {}", m.id, f.name);
                    }
                }
            }
        }
    }
}

#[test]
fn cube_relations_are_twelve_convex_right_angle_edges_and_eight_vertices() {
    let m = parse("id: cube\nparts:\n  - {name: c, rpy: [0.3, -0.2, 1.1], xyz: [1, 2, 3], reflectivity: 0.5, box: {size: [1, 2, 3]}}\n").unwrap();
    let r = &m.relations;
    assert_eq!(r.edges.len(), 12);
    let total: f64 = r.edges.iter().map(|e| e.length_m).sum();
    assert!((total - 4.0 * (1.0 + 2.0 + 3.0)).abs() < 1e-9);
    for e in &r.edges {
        assert_eq!(e.convexity, Convexity::Convex);
        assert!((e.dihedral_angle_rad - PI / 2.0).abs() < 1e-9);
    }
    assert_eq!(r.vertices.len(), 8);
    assert!(r.vertices.iter().all(|v| v.faces.len() == 3));
    for (k, adj) in r.adjacency.iter().enumerate() {
        assert_eq!(adj.len(), 4, "face {}", k + 1);
        // Opposite faces (+x / -x are ids 1 / 2) are not adjacent.
    }
    assert!(!r.adjacent(1, 2) && r.adjacent(1, 3));
}

#[test]
fn box_standing_on_a_box_gives_concave_edges() {
    let m = parse("id: t\nparts:\n  - {name: big, reflectivity: 0.5, box: {size: [2, 2, 2]}}\n  - {name: small, xyz: [0.2, 0.1, 1.25], reflectivity: 0.5, box: {size: [0.5, 0.5, 0.5]}}\n").unwrap();
    let top = m.faces.iter().find(|f| f.name == "big.+z").unwrap().face_id;
    let concave: Vec<_> = m
        .relations
        .edges
        .iter()
        .filter(|e| e.faces.contains(&top) && e.convexity == Convexity::Concave)
        .collect();
    assert_eq!(concave.len(), 4, "{:?}", m.relations.edges);
    for e in concave {
        assert!((e.dihedral_angle_rad - 1.5 * PI).abs() < 1e-9);
        assert!((e.length_m - 0.5).abs() < 1e-9);
    }
}

#[test]
fn cylinder_caps_and_standing_cylinder_give_circle_edges() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    let m = lib.get("box_satellite").unwrap();
    let id = |n: &str| m.faces.iter().find(|f| f.name == n).unwrap().face_id;
    let e = m
        .relations
        .edge_between(id("docking_port.side"), id("docking_port.+z"))
        .unwrap();
    assert_eq!(e.convexity, Convexity::Convex);
    assert!(
        matches!(e.geometry, EdgeGeometry::Circle { radius_m, .. } if (radius_m - 0.25).abs() < 1e-12)
    );
    let e = m
        .relations
        .edge_between(id("docking_port.side"), id("bus.+x"))
        .unwrap();
    assert_eq!(e.convexity, Convexity::Concave);
    assert!((e.dihedral_angle_rad - 1.5 * PI).abs() < 1e-12);
    // Bus corners are vertices of three bus faces.
    for p in ["P1", "P2", "P3"] {
        let fp = m.feature_points[p];
        assert!(
            m.relations
                .vertices
                .iter()
                .any(|v| (v.position - fp).norm() < 1e-6 && v.faces.len() >= 3),
            "{p}"
        );
    }
}

#[test]
fn obj_mesh_groups_into_hexagonal_prism_faces() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    let m = lib.get("hex_satellite").unwrap();
    let bus: Vec<_> = m
        .faces
        .iter()
        .filter(|f| f.name.starts_with("bus."))
        .collect();
    assert_eq!(bus.len(), 8);
    let (r, h) = (0.9, 1.8);
    let hex = 1.5 * 3f64.sqrt() * r * r;
    assert_eq!(
        bus.iter()
            .filter(|f| (f.area_m2 - hex).abs() < 1e-6)
            .count(),
        2
    );
    assert_eq!(
        bus.iter()
            .filter(|f| (f.area_m2 - r * h).abs() < 1e-6)
            .count(),
        6
    );
    for f in &bus {
        let FaceKind::Plane { polygon, .. } = &f.kind else {
            panic!()
        };
        assert!(
            polygon.len() == 4 || polygon.len() == 6,
            "{} has {} corners",
            f.name,
            polygon.len()
        );
    }
    // Hexagonal prism side edges meet at 120 deg (convex), top edges at 90 deg.
    let sides: Vec<u16> = bus
        .iter()
        .filter(|f| (f.area_m2 - r * h).abs() < 1e-6)
        .map(|f| f.face_id)
        .collect();
    let n120 = m
        .relations
        .edges
        .iter()
        .filter(|e| sides.contains(&e.faces[0]) && sides.contains(&e.faces[1]))
        .inspect(|e| {
            assert_eq!(e.convexity, Convexity::Convex);
            assert!((e.dihedral_angle_rad - 2.0 * PI / 3.0).abs() < 1e-6);
        })
        .count();
    assert_eq!(n120, 6);
}

#[test]
fn stl_cube_loads_and_groups_into_six_unit_faces() {
    let d = tmpdir("stl");
    let c = [
        [0f32, 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [1., 1., 1.],
        [0., 1., 1.],
    ];
    let quads = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ];
    let mut tris = Vec::new();
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            tris.push(stl_io::Triangle {
                normal: stl_io::Normal::new([0.0; 3]),
                vertices: t.map(|i| stl_io::Vertex::new(c[i])),
            });
        }
    }
    let mut f = std::fs::File::create(d.join("cube.stl")).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
    std::fs::write(d.join("m.yaml"), "id: stlcube\nparts:\n  - {name: hull, reflectivity: 0.5, mesh: {file: cube.stl, scale: 2.0}}\n").unwrap();
    let m = ObjectModel::from_yaml_file(d.join("m.yaml")).unwrap();
    assert_eq!(m.faces.len(), 6);
    assert!(m.faces.iter().all(|f| (f.area_m2 - 4.0).abs() < 1e-9));
    assert_eq!(m.relations.edges.len(), 12);
    assert_eq!(m.relations.vertices.len(), 8);
    assert!((m.triangulate(1e-3).triangles.len()) == 12);
}

#[test]
fn symmetry_rotations_map_faces_onto_faces() {
    let lib = ModelLibrary::load_dir(models_dir()).unwrap();
    let m = lib.get("truss_strut").unwrap();
    assert_eq!(m.symmetry.len(), 8);
    for q in &m.symmetry {
        for f in &m.faces {
            let found = m.faces.iter().any(|g| {
                (g.area_m2 - f.area_m2).abs() < 1e-9
                    && match (&f.kind, &g.kind) {
                        (
                            FaceKind::Plane {
                                normal: n1,
                                offset_m: o1,
                                ..
                            },
                            FaceKind::Plane {
                                normal: n2,
                                offset_m: o2,
                                ..
                            },
                        ) => {
                            (q * n1.into_inner() - n2.into_inner()).norm() < 1e-9
                                && (o1 - o2).abs() < 1e-9
                        }
                        (
                            FaceKind::Cylinder {
                                axis: a1,
                                center: c1,
                                ..
                            },
                            FaceKind::Cylinder {
                                axis: a2,
                                center: c2,
                                ..
                            },
                        ) => {
                            (q * a1.into_inner()).cross(a2).norm() < 1e-9
                                && (q * c1 - c2).norm() < 1e-9
                        }
                        _ => false,
                    }
            });
            assert!(found, "rotation {q:?} maps {} onto no face", f.name);
        }
    }
}

fn expect_invalid(text: &str, field: &str, value_part: &str) {
    match parse(text) {
        Err(e @ ModelError::InvalidValue { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains(field) && s.contains(value_part) && s.contains("test.yaml"),
                "message `{s}` lacks {field} / {value_part}"
            );
        }
        other => panic!("expected InvalidValue for {field}, got {other:?}"),
    }
}

#[test]
fn malformed_models_fail_naming_file_field_and_value() {
    expect_invalid(
        "id: t\nparts:\n  - {name: b, reflectivity: 0.5, box: {size: [1, .nan, 1]}}\n",
        "parts[0].box.size[1]",
        "NaN",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: c, reflectivity: 0.5, cylinder: {radius: -0.1, length: 1}}\n",
        "parts[0].cylinder.radius",
        "-0.1",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: c, reflectivity: 1.5, sphere: {radius: 1}}\n",
        "parts[0].reflectivity",
        "1.5",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: p, reflectivity: 0.5, plate: {vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]}}\n",
        "parts[0].plate.vertices",
        "[1.0, 1.0]",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: p, reflectivity: 0.5, plate: {vertices: [[0, 0], [1, 0]]}}\n",
        "parts[0].plate.vertices",
        "[1.0, 0.0]",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: x, reflectivity: 0.5, box: {size: [1, 1, 1]}, sphere: {radius: 1}}\n",
        "parts[0]",
        "found 2",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: x, reflectivity: 0.5}\n",
        "parts[0]",
        "found 0",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: x, xyz: [0, .inf, 0], reflectivity: 0.5, sphere: {radius: 1}}\n",
        "parts[0].xyz",
        "inf",
    );
    expect_invalid(
        "id: t\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1}}\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1}}\n",
        "parts[1].name",
        "x",
    );
    expect_invalid("id: t\nparts: []\n", "parts", "[]");
    expect_invalid(
        "id: t\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1}}\nsymmetry:\n  - {axis: [0, 0, 0], angle_rad: 1}\n",
        "symmetry[0].axis",
        "0.0",
    );
    // Unknown fields are rejected by the parser with the field name.
    for (text, word) in [
        (
            "id: t\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1, colour: red}}\n",
            "colour",
        ),
        (
            "id: t\nmass_kg: 3\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1}}\n",
            "mass_kg",
        ),
        (
            "id: t\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: one}}\n",
            "radius",
        ),
    ] {
        let e = parse(text).unwrap_err();
        assert!(
            matches!(e, ModelError::Yaml { .. }) && e.to_string().contains(word),
            "{e}"
        );
    }
    let e = parse("id: t\nparts:\n  - {name: h, reflectivity: 0.5, mesh: {file: missing.stl}}\n")
        .unwrap_err();
    assert!(
        matches!(e, ModelError::Mesh { .. }) && e.to_string().contains("missing.stl"),
        "{e}"
    );
    let e = parse("id: t\nparts:\n  - {name: h, reflectivity: 0.5, mesh: {file: hull.ply}}\n")
        .unwrap_err();
    assert!(e.to_string().contains("ply"), "{e}");
}

#[test]
fn library_rejects_duplicate_ids_and_empty_directories() {
    let d = tmpdir("dup");
    assert!(matches!(
        ModelLibrary::load_dir(&d),
        Err(ModelError::EmptyLibrary { .. })
    ));
    let text = "id: same\nparts:\n  - {name: x, reflectivity: 0.5, sphere: {radius: 1}}\n";
    std::fs::write(d.join("a.yaml"), text).unwrap();
    std::fs::write(d.join("b.yaml"), text).unwrap();
    let e = ModelLibrary::load_dir(&d).unwrap_err();
    assert!(
        matches!(e, ModelError::DuplicateId { .. }) && e.to_string().contains("same"),
        "{e}"
    );
    assert!(matches!(
        ModelLibrary::load_dir(d.join("nope")),
        Err(ModelError::Io { .. })
    ));
}

#[test]
fn plate_winding_does_not_change_area() {
    let cw = parse("id: t\nparts:\n  - {name: p, reflectivity: 0.5, plate: {vertices: [[0, 0], [0, 1], [3, 1], [3, 0]]}}\n").unwrap();
    assert!((cw.faces[0].area_m2 - 3.0).abs() < 1e-12);
    assert!(cw.faces[0].two_sided);
    let _ = Point2::new(0.0, 0.0);
}
