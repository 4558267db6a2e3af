//! Small polygon helpers: Newell normals, 2D point-in-polygon, ear clipping.

use nalgebra::{Point2, Point3, Vector3};

/// Newell's method: area-weighted normal of a 3D polygon (length = 2 × area).
pub(crate) fn newell(poly: &[Point3<f64>]) -> Vector3<f64> {
    let mut n = Vector3::zeros();
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        n.x += (p.y - q.y) * (p.z + q.z);
        n.y += (p.z - q.z) * (p.x + q.x);
        n.z += (p.x - q.x) * (p.y + q.y);
    }
    n
}

/// Signed area of a 2D polygon (positive when counter-clockwise).
pub(crate) fn signed_area_2d(poly: &[Point2<f64>]) -> f64 {
    let mut a = 0.0;
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        a += p.x * q.y - q.x * p.y;
    }
    0.5 * a
}

fn cross2(o: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Whether two closed segments properly intersect or touch (used for simplicity checks).
fn segments_intersect(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: Point2<f64>) -> bool {
    let d1 = cross2(c, d, a);
    let d2 = cross2(c, d, b);
    let d3 = cross2(a, b, c);
    let d4 = cross2(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Point2<f64>, q: Point2<f64>, r: Point2<f64>, v: f64| {
        v == 0.0
            && r.x >= p.x.min(q.x)
            && r.x <= p.x.max(q.x)
            && r.y >= p.y.min(q.y)
            && r.y <= p.y.max(q.y)
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// Whether a 2D polygon is simple (no two non-adjacent edges touch, no repeated vertex).
pub(crate) fn is_simple_2d(poly: &[Point2<f64>]) -> bool {
    let n = poly.len();
    for i in 0..n {
        for j in (i + 1)..n {
            if (poly[i] - poly[j]).norm() == 0.0 {
                return false;
            }
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                continue;
            }
            if segments_intersect(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]) {
                return false;
            }
        }
    }
    true
}

/// Distance from point `p` to segment `a`–`b` in 2D.
pub(crate) fn dist_point_segment_2d(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Point in polygon, boundary (within `tol`) counted as inside.
pub(crate) fn point_in_polygon_2d(p: Point2<f64>, poly: &[Point2<f64>], tol: f64) -> bool {
    let n = poly.len();
    for i in 0..n {
        if dist_point_segment_2d(p, poly[i], poly[(i + 1) % n]) <= tol {
            return true;
        }
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Ear-clipping triangulation of a simple counter-clockwise 2D polygon; returns index triples (CCW).
pub(crate) fn ear_clip(poly: &[Point2<f64>]) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..poly.len()).collect();
    if signed_area_2d(poly) < 0.0 {
        idx.reverse();
    }
    let mut out = Vec::with_capacity(poly.len().saturating_sub(2));
    let mut guard = 0usize;
    while idx.len() > 3 && guard < 10 * poly.len() * poly.len() + 10 {
        guard += 1;
        let n = idx.len();
        let mut clipped = false;
        for k in 0..n {
            let (ia, ib, ic) = (idx[(k + n - 1) % n], idx[k], idx[(k + 1) % n]);
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            if cross2(a, b, c) <= 0.0 {
                continue; // reflex or degenerate
            }
            let contains = idx.iter().any(|&m| {
                if m == ia || m == ib || m == ic {
                    return false;
                }
                let p = poly[m];
                cross2(a, b, p) >= 0.0 && cross2(b, c, p) >= 0.0 && cross2(c, a, p) >= 0.0
            });
            if contains {
                continue;
            }
            out.push([ia, ib, ic]);
            idx.remove(k);
            clipped = true;
            break;
        }
        if !clipped {
            break; // numerically degenerate remainder: fan it
        }
    }
    for k in 1..idx.len().saturating_sub(1) {
        out.push([idx[0], idx[k], idx[k + 1]]);
    }
    out
}

/// Orthonormal in-plane basis (u, v) with u × v = n.
pub(crate) fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = n.cross(&helper).normalize();
    let v = n.cross(&u);
    (u, v)
}

/// Number of segments of a regular polygon inscribed in a circle of `radius` whose sagitta does not
/// exceed `max_chord_error` (at least 8, at most 4096).
pub fn circle_segments(radius: f64, max_chord_error: f64) -> usize {
    if max_chord_error.is_nan() || max_chord_error <= 0.0 || max_chord_error >= radius {
        return 8;
    }
    let half = (1.0 - max_chord_error / radius).acos();
    ((std::f64::consts::PI / half).ceil() as usize).clamp(8, 4096)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ear_clip_l_shape_area() {
        let p: Vec<Point2<f64>> = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ]
        .iter()
        .map(|v| Point2::new(v[0], v[1]))
        .collect();
        let tris = ear_clip(&p);
        assert_eq!(tris.len(), 4);
        let a: f64 = tris
            .iter()
            .map(|t| 0.5 * cross2(p[t[0]], p[t[1]], p[t[2]]))
            .sum();
        assert!((a - 3.0).abs() < 1e-12);
    }

    #[test]
    fn bowtie_is_not_simple() {
        let p: Vec<Point2<f64>> = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]
            .iter()
            .map(|v| Point2::new(v[0], v[1]))
            .collect();
        assert!(!is_simple_2d(&p));
    }

    #[test]
    fn circle_segments_meet_chord_error() {
        for &(r, e) in &[(1.0, 1e-3), (0.1, 1e-4), (3.0, 1e-2)] {
            let n = circle_segments(r, e);
            let sag = r * (1.0 - (std::f64::consts::PI / n as f64).cos());
            assert!(sag <= e * (1.0 + 1e-12), "r {r} e {e} n {n} sag {sag}");
        }
    }
}
