//! Mesh parts: loading STL/OBJ triangles and grouping coplanar adjacent triangles into planar faces.

use nalgebra::{Point3, Unit, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// Angle within which adjacent triangles count as coplanar \[rad\].
pub const COPLANAR_ANGLE_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// Load every triangle of an STL (binary or ASCII) or OBJ file, scaled to metres.
/// Degenerate (zero-area) triangles are dropped. Errors are messages for [`crate::ModelError::Mesh`].
pub(crate) fn load_triangles(file: &Path, scale: f64) -> Result<Vec<[Point3<f64>; 3]>, String> {
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let mut tris = Vec::new();
    match ext.as_str() {
        "stl" => {
            let mut f = std::fs::File::open(file).map_err(|e| e.to_string())?;
            let m = stl_io::read_stl(&mut f).map_err(|e| format!("not a valid STL file: {e}"))?;
            for t in &m.faces {
                let mut tri = [Point3::origin(); 3];
                for (k, &vi) in t.vertices.iter().enumerate() {
                    let v = m
                        .vertices
                        .get(vi)
                        .ok_or_else(|| format!("vertex index {vi} out of range"))?;
                    tri[k] = Point3::new(v[0] as f64, v[1] as f64, v[2] as f64) * scale;
                }
                tris.push(tri);
            }
        }
        "obj" => {
            let opts = tobj::LoadOptions {
                triangulate: true,
                single_index: true,
                ..Default::default()
            };
            let (models, _materials) =
                tobj::load_obj(file, &opts).map_err(|e| format!("not a valid OBJ file: {e}"))?;
            for m in &models {
                let pos = &m.mesh.positions;
                for t in m.mesh.indices.chunks(3) {
                    if t.len() < 3 {
                        continue;
                    }
                    let mut tri = [Point3::origin(); 3];
                    for (k, &vi) in t.iter().enumerate() {
                        let i = vi as usize * 3;
                        let p = pos
                            .get(i..i + 3)
                            .ok_or_else(|| format!("vertex index {vi} out of range"))?;
                        tri[k] = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64) * scale;
                    }
                    tris.push(tri);
                }
            }
        }
        other => {
            return Err(format!(
                "unsupported mesh extension `{other}` (use .stl or .obj)"
            ));
        }
    }
    if tris
        .iter()
        .flatten()
        .any(|p| !p.coords.iter().all(|x| x.is_finite()))
    {
        return Err("the mesh contains non-finite coordinates".into());
    }
    tris.retain(|t| (t[1] - t[0]).cross(&(t[2] - t[0])).norm() > 1e-12);
    if tris.is_empty() {
        return Err("the mesh has no non-degenerate triangle".into());
    }
    Ok(tris)
}

/// A planar group of mesh triangles.
pub(crate) struct PlanarGroup {
    pub normal: Unit<Vector3<f64>>,
    pub offset_m: f64,
    pub boundary: Vec<Point3<f64>>,
    pub area_m2: f64,
    pub triangles: Vec<[Point3<f64>; 3]>,
}

fn key(p: &Point3<f64>, q: f64) -> (i64, i64, i64) {
    (
        (p.x / q).round() as i64,
        (p.y / q).round() as i64,
        (p.z / q).round() as i64,
    )
}

/// Group edge-adjacent triangles whose normals agree within [`COPLANAR_ANGLE_RAD`] and whose vertices lie
/// on the seed triangle's plane (within 1e-4 of the mesh size) into planar faces.
pub(crate) fn group_coplanar(tris: &[[Point3<f64>; 3]]) -> Vec<PlanarGroup> {
    let size = tris
        .iter()
        .flatten()
        .map(|p| p.coords.amax())
        .fold(0.0, f64::max)
        .max(1e-3);
    let weld = size * 1e-7;
    let dist_tol = size * 1e-4;
    // Weld vertices.
    let mut ids: HashMap<(i64, i64, i64), usize> = HashMap::new();
    let mut verts: Vec<Point3<f64>> = Vec::new();
    let tri_v: Vec<[usize; 3]> = tris
        .iter()
        .map(|t| {
            let mut out = [0; 3];
            for k in 0..3 {
                let n = verts.len();
                out[k] = *ids.entry(key(&t[k], weld)).or_insert_with(|| {
                    verts.push(t[k]);
                    n
                });
            }
            out
        })
        .collect();
    let normals: Vec<Vector3<f64>> = tris
        .iter()
        .map(|t| (t[1] - t[0]).cross(&(t[2] - t[0])))
        .collect();
    let mut edge_tris: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, v) in tri_v.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            edge_tris.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    let cos_tol = COPLANAR_ANGLE_RAD.cos();
    let mut group_of = vec![usize::MAX; tris.len()];
    let mut groups = Vec::new();
    for seed in 0..tris.len() {
        if group_of[seed] != usize::MAX {
            continue;
        }
        let g = groups.len();
        let n0 = normals[seed].normalize();
        let d0 = n0.dot(&tris[seed][0].coords);
        let mut members = vec![seed];
        group_of[seed] = g;
        let mut stack = vec![seed];
        while let Some(t) = stack.pop() {
            let v = tri_v[t];
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                for &o in &edge_tris[&(a.min(b), a.max(b))] {
                    if group_of[o] != usize::MAX {
                        continue;
                    }
                    let no = normals[o].normalize();
                    let on_plane = tris[o]
                        .iter()
                        .all(|p| (n0.dot(&p.coords) - d0).abs() <= dist_tol);
                    if no.dot(&n0) >= cos_tol && on_plane {
                        group_of[o] = g;
                        members.push(o);
                        stack.push(o);
                    }
                }
            }
        }
        groups.push(members);
    }
    groups
        .into_iter()
        .enumerate()
        .map(|(g, members)| {
            let nsum: Vector3<f64> = members.iter().map(|&t| normals[t]).sum();
            let area_m2 = 0.5 * members.iter().map(|&t| normals[t].norm()).sum::<f64>();
            let normal = Unit::new_normalize(nsum);
            let offset_m = members
                .iter()
                .flat_map(|&t| tris[t].iter())
                .map(|p| normal.dot(&p.coords))
                .sum::<f64>()
                / (3 * members.len()) as f64;
            // Boundary: directed edges of the group whose twin is not in the group.
            let mut next: HashMap<usize, usize> = HashMap::new();
            for &t in &members {
                let v = tri_v[t];
                for k in 0..3 {
                    let (a, b) = (v[k], v[(k + 1) % 3]);
                    let interior = edge_tris[&(a.min(b), a.max(b))]
                        .iter()
                        .filter(|&&o| o != t && group_of[o] == g)
                        .count()
                        > 0;
                    if !interior {
                        next.insert(a, b);
                    }
                }
            }
            // Chain loops, keep the longest.
            let mut best: Vec<usize> = Vec::new();
            let mut used: std::collections::HashSet<usize> = std::collections::HashSet::new();
            let mut starts: Vec<usize> = next.keys().copied().collect();
            starts.sort_unstable();
            for s in starts {
                if used.contains(&s) {
                    continue;
                }
                let mut lp = vec![s];
                used.insert(s);
                let mut cur = s;
                while let Some(&n) = next.get(&cur) {
                    if n == s || used.contains(&n) || lp.len() > next.len() {
                        break;
                    }
                    used.insert(n);
                    lp.push(n);
                    cur = n;
                }
                if lp.len() > best.len() {
                    best = lp;
                }
            }
            // Drop collinear boundary vertices so a quad split into triangles gives 4 corners.
            let pts: Vec<Point3<f64>> = best.iter().map(|&i| verts[i]).collect();
            let mut boundary = Vec::with_capacity(pts.len());
            let m = pts.len();
            for i in 0..m {
                let (p, c, n) = (pts[(i + m - 1) % m], pts[i], pts[(i + 1) % m]);
                let cr = (c - p).cross(&(n - c)).norm();
                if cr > 1e-9 * (c - p).norm() * (n - c).norm() + 1e-18 {
                    boundary.push(c);
                }
            }
            PlanarGroup {
                normal,
                offset_m,
                boundary,
                area_m2,
                triangles: members.iter().map(|&t| tris[t]).collect(),
            }
        })
        .collect()
}
