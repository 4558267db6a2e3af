//! An RViz view of a feature map: `visualization_msgs/MarkerArray` (the node's
//! `segmentation/markers`), built from the `fts_msgs/FeatureMap` alone, so that a map from a
//! rosbag or another publisher converts the same way.
//!
//! One array per frame, in the feature map's frame and stamp:
//! - first a `DELETEALL` (the surfaces of the previous frame disappear with it);
//! - `surfaces`: each surface's boundary polygon, closed, as a `LINE_STRIP`, id = surface id,
//!   colour [`surface_color`] of that id;
//! - `surface_ids`: the id and model of each surface as text at its centroid (`"7 plane"`),
//!   the id being the value of its pixels in `segmentation/labels`;
//! - `normals`: an `ARROW` from each centroid along the surface's outward normal;
//! - `edges`: each edge's visible 3D segment (`LINE_LIST` of its two ends), id = edge id,
//!   coloured by kind ([`edge_color`]: convex roof red, concave roof blue, occluding step yellow);
//! - `vertices`: a `SPHERE` at each vertex, id = vertex id.
//!
//! Sizes are angles seen from the sensor ([`LINE_WIDTH_RAD`] and the others): a marker at range
//! r is that angle times r across, so it looks the same in the sensor's view at 2 m and at 30 m.
//! A feature whose points are not all finite, or whose id does not fit a marker id (`int32`), is
//! left out and counted in [`FeatureMarkers::skipped`].

use fts_msgs::geometry_msgs::{Point, Pose, Vector3};
use fts_msgs::msg::{Edge, FeatureMap, Surface};
use fts_msgs::std_msgs::{ColorRGBA, Header};
use fts_msgs::visualization_msgs::{Marker, MarkerArray};

/// Width of boundary and edge lines, as an angle seen from the sensor [rad] (a pixel of the
/// default 256x256 raster over 20 deg is 1.36 mrad).
pub const LINE_WIDTH_RAD: f64 = 0.002;
/// Diameter of a vertex sphere, as an angle seen from the sensor [rad].
pub const VERTEX_DIAMETER_RAD: f64 = 0.008;
/// Height of the surface id text, as an angle seen from the sensor [rad].
pub const TEXT_HEIGHT_RAD: f64 = 0.012;
/// Length of a normal arrow, as an angle seen from the sensor [rad] (at 10 m, 0.5 m).
pub const NORMAL_LENGTH_RAD: f64 = 0.05;
/// Smallest size of any marker [m] (a feature at the sensor's origin would otherwise vanish).
pub const MIN_SIZE_M: f64 = 1e-3;

/// Namespace of the boundary polygons.
pub const NS_SURFACES: &str = "surfaces";
/// Namespace of the surface id texts.
pub const NS_SURFACE_IDS: &str = "surface_ids";
/// Namespace of the normal arrows.
pub const NS_NORMALS: &str = "normals";
/// Namespace of the edges.
pub const NS_EDGES: &str = "edges";
/// Namespace of the vertices.
pub const NS_VERTICES: &str = "vertices";

/// The markers of one feature map, and how many features were left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeatureMarkers {
    /// `DELETEALL`, then the markers of the namespaces above.
    pub markers: MarkerArray,
    /// Features left out: a non-finite point, normal or position, or an id above `i32::MAX`.
    pub skipped: usize,
}

/// The colour of surface `id`: hues a golden angle apart (ids close together get distinct
/// colours), saturation 0.75, value 0.95, opaque.
pub fn surface_color(id: u32) -> ColorRGBA {
    const GOLDEN: f64 = 0.618_033_988_749_895;
    let h = (f64::from(id) * GOLDEN).fract() * 6.0;
    let (s, v) = (0.75, 0.95);
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    rgba(r + m, g + m, b + m, 1.0)
}

/// [`surface_color`] of `id` in 8-bit red, green, blue (rounded), as in
/// [`crate::Segmentation::labels_color_image`].
pub fn surface_rgb8(id: u32) -> [u8; 3] {
    let c = surface_color(id);
    [c.r, c.g, c.b].map(|x| (x * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// Colour of a pixel without a return in [`crate::Segmentation::labels_color_image`].
pub const RGB8_INVALID: [u8; 3] = [0, 0, 0];
/// Colour of a step pixel in no surface (dark yellow).
pub const RGB8_STEP: [u8; 3] = [110, 90, 0];
/// Colour of a roof pixel in no surface (dark red).
pub const RGB8_ROOF: [u8; 3] = [110, 20, 20];
/// Colour of a flat pixel in no surface (a noise region; grey).
pub const RGB8_FLAT_UNGROUPED: [u8; 3] = [70, 70, 70];

/// The colour of an edge of kind `kind` (`fts_msgs/Edge` TYPE_*): convex roof red, concave roof
/// blue, occluding step yellow, any other code grey.
pub fn edge_color(kind: u8) -> ColorRGBA {
    match kind {
        Edge::TYPE_CONVEX_ROOF => rgba(1.0, 0.25, 0.2, 1.0),
        Edge::TYPE_CONCAVE_ROOF => rgba(0.2, 0.5, 1.0, 1.0),
        Edge::TYPE_OCCLUDING_STEP => rgba(1.0, 0.85, 0.1, 1.0),
        _ => rgba(0.6, 0.6, 0.6, 1.0),
    }
}

/// The name of a surface model code (`fts_msgs/Surface` TYPE_*).
pub fn surface_type_name(kind: u8) -> &'static str {
    match kind {
        Surface::TYPE_PLANE => "plane",
        Surface::TYPE_CYLINDER => "cylinder",
        Surface::TYPE_SPHERE => "sphere",
        Surface::TYPE_QUADRIC => "quadric",
        _ => "unknown",
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> ColorRGBA {
    ColorRGBA {
        r: r as f32,
        g: g as f32,
        b: b as f32,
        a: a as f32,
    }
}

fn finite(p: &Point) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

fn norm(p: &Point) -> f64 {
    (p.x * p.x + p.y * p.y + p.z * p.z).sqrt()
}

/// `angle_rad` seen from the sensor at the distance of `at`, at least [`MIN_SIZE_M`] [m].
fn size_at(angle_rad: f64, at: &Point) -> f64 {
    (angle_rad * norm(at)).max(MIN_SIZE_M)
}

/// The pose at `p` with the identity orientation (`Quaternion::default()`).
fn pose_at(p: Point) -> Pose {
    Pose {
        position: p,
        ..Default::default()
    }
}

/// A marker of `header` with the identity pose (the default: points in the header's frame).
fn marker(header: &Header, ns: &str, id: i32, r#type: i32) -> Marker {
    Marker {
        header: header.clone(),
        ns: ns.into(),
        id,
        r#type,
        action: Marker::ADD,
        ..Default::default()
    }
}

/// The markers of `map` (module documentation).
pub fn feature_markers(map: &FeatureMap) -> FeatureMarkers {
    let h = &map.header;
    let mut out = vec![Marker {
        action: Marker::DELETEALL,
        ..marker(h, "", 0, Marker::ARROW)
    }];
    let mut skipped = 0;
    for s in &map.surfaces {
        let Ok(id) = i32::try_from(s.id) else {
            skipped += 1;
            continue;
        };
        let n = &s.normal;
        let c = &s.centroid;
        let normal_finite = n.x.is_finite() && n.y.is_finite() && n.z.is_finite();
        if !(finite(c) && normal_finite && s.boundary.iter().all(finite)) {
            skipped += 1;
            continue;
        }
        let color = surface_color(s.id);
        if s.boundary.len() >= 2 {
            let mut line = marker(h, NS_SURFACES, id, Marker::LINE_STRIP);
            line.scale.x = size_at(LINE_WIDTH_RAD, c);
            line.color = color;
            line.points = s.boundary.clone();
            line.points.push(s.boundary[0]);
            out.push(line);
        }
        let mut text = marker(h, NS_SURFACE_IDS, id, Marker::TEXT_VIEW_FACING);
        text.pose = pose_at(*c);
        text.scale.z = size_at(TEXT_HEIGHT_RAD, c);
        text.color = rgba(1.0, 1.0, 1.0, 1.0);
        text.text = format!("{} {}", s.id, surface_type_name(s.r#type));
        out.push(text);
        let len = size_at(NORMAL_LENGTH_RAD, c);
        let mut arrow = marker(h, NS_NORMALS, id, Marker::ARROW);
        // Shaft and head diameters, head length (RViz's arrow from two points).
        arrow.scale = Vector3 {
            x: 0.05 * len,
            y: 0.1 * len,
            z: 0.2 * len,
        };
        arrow.color = color;
        arrow.points = vec![
            *c,
            Point {
                x: c.x + len * n.x,
                y: c.y + len * n.y,
                z: c.z + len * n.z,
            },
        ];
        out.push(arrow);
    }
    for e in &map.edges {
        let Ok(id) = i32::try_from(e.id) else {
            skipped += 1;
            continue;
        };
        if !finite(&e.start) || !finite(&e.end) {
            skipped += 1;
            continue;
        }
        let mid = Point {
            x: 0.5 * (e.start.x + e.end.x),
            y: 0.5 * (e.start.y + e.end.y),
            z: 0.5 * (e.start.z + e.end.z),
        };
        let mut line = marker(h, NS_EDGES, id, Marker::LINE_LIST);
        line.scale.x = size_at(LINE_WIDTH_RAD, &mid);
        line.color = edge_color(e.r#type);
        line.points = vec![e.start, e.end];
        out.push(line);
    }
    for v in &map.vertices {
        let Ok(id) = i32::try_from(v.id) else {
            skipped += 1;
            continue;
        };
        if !finite(&v.position) {
            skipped += 1;
            continue;
        }
        let mut sphere = marker(h, NS_VERTICES, id, Marker::SPHERE);
        sphere.pose = pose_at(v.position);
        let d = size_at(VERTEX_DIAMETER_RAD, &v.position);
        sphere.scale = Vector3 { x: d, y: d, z: d };
        sphere.color = rgba(1.0, 1.0, 1.0, 1.0);
        out.push(sphere);
    }
    FeatureMarkers {
        markers: MarkerArray { markers: out },
        skipped,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn surface_colours_are_valid_and_neighbouring_ids_differ() {
        for id in 0..200u32 {
            let c = surface_color(id);
            for x in [c.r, c.g, c.b] {
                assert!((0.0..=1.0).contains(&x), "id {id}: {c:?}");
            }
            assert_eq!(c.a, 1.0);
            // Value 0.95, saturation 0.75: max 0.95, min 0.2375.
            let (hi, lo) = (c.r.max(c.g).max(c.b), c.r.min(c.g).min(c.b));
            assert!(
                (hi - 0.95).abs() < 1e-6 && (lo - 0.2375).abs() < 1e-6,
                "{c:?}"
            );
            let d = surface_color(id + 1);
            let dist = ((c.r - d.r).powi(2) + (c.g - d.g).powi(2) + (c.b - d.b).powi(2)).sqrt();
            // Hues 0.618 turns apart (0.382 the other way): far apart on the colour wheel.
            assert!(dist > 0.3, "ids {id} and {}: {c:?} {d:?}", id + 1);
        }
    }

    #[test]
    fn non_finite_features_and_oversized_ids_are_left_out_and_counted() {
        let p = |x, y, z| Point { x, y, z };
        let good = Surface {
            id: 1,
            normal: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -1.0,
            },
            centroid: p(0.0, 0.0, 5.0),
            boundary: vec![p(-1.0, -1.0, 5.0), p(1.0, -1.0, 5.0), p(1.0, 1.0, 5.0)],
            ..Default::default()
        };
        let mut nan_boundary = good.clone();
        nan_boundary.id = 2;
        nan_boundary.boundary[1].y = f64::NAN;
        let mut big = good.clone();
        big.id = u32::MAX;
        let mut nan_normal = good.clone();
        nan_normal.id = 3;
        nan_normal.normal.x = f64::INFINITY;
        let map = FeatureMap {
            surfaces: vec![good, nan_boundary, big, nan_normal],
            edges: vec![Edge {
                id: 0,
                start: p(0.0, f64::NAN, 1.0),
                end: p(0.0, 0.0, 1.0),
                ..Default::default()
            }],
            ..Default::default()
        };
        let m = feature_markers(&map);
        assert_eq!(m.skipped, 4);
        // DELETEALL and the three markers of surface 1.
        assert_eq!(m.markers.markers.len(), 4);
        assert!(m.markers.markers[1..].iter().all(|k| k.id == 1));
    }
}
