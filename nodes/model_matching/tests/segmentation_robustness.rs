//! The model tables that let the matcher accept what a real range segmentation reports (rounded
//! convex edges, coplanar merges), and the visibility criterion of the identification check.
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::evaluation::face_pixel_counts;
use model_matching::model::ModelFaceKind;

#[test]
fn segmentable_pixels_need_a_window_of_one_face() {
    // 20 x 20 image: face 1 a 10 x 10 block; face 2 a 2 px strip touching it (narrower than the 5 x 5
    // window, so every window centred on it also sees face 1); face 3 a 3 px strip alone against the
    // background (no returns from space, so its windows see only face 3: 15 returns >= 9).
    let (w, h) = (20, 20);
    let mut labels = vec![0u16; w * h];
    for r in 2..12 {
        for c in 2..12 {
            labels[r * w + c] = 1;
        }
        for c in 12..14 {
            labels[r * w + c] = 2;
        }
    }
    for r in 14..20 {
        for c in 15..18 {
            labels[r * w + c] = 3;
        }
    }
    let counts = face_pixel_counts(&labels, w, h, 2, 9);
    let get = |id: u16| counts.iter().find(|e| e.0 == id).copied().unwrap();
    assert_eq!(get(1), (1, 100, 100));
    assert_eq!(get(2), (2, 20, 0));
    assert_eq!(get(3), (3, 18, 18));
    // A window needs min_window_points returns of the face: a 1 px line has at most 5.
    let mut line = vec![0u16; w * h];
    for r in 0..h {
        line[r * w + 10] = 4;
    }
    assert_eq!(face_pixel_counts(&line, w, h, 2, 9), vec![(4, 20, 0)]);
}

#[test]
fn convex_edges_are_also_offered_as_rounded_cylinders() {
    let m = common::matcher();
    // Cubesat body 0.1 x 0.1 m: the four long edges, radius between the face-centroid distance
    // (0.05 m) and the edge distance (0.0707 m) from the body axis, which is what the segmentation
    // fits to two 7 px faces at 10 m (0.061-0.069 m).
    let cubesat = m.models().iter().find(|x| x.id == "cubesat_3u").unwrap();
    let long: Vec<f64> = cubesat
        .faces
        .iter()
        .filter(|f| f.parts.len() == 2)
        .filter_map(|f| match f.kind {
            ModelFaceKind::Cylinder {
                axis,
                radius_m,
                length_m,
                ..
            } if axis.z.abs() > 0.99 && length_m > 0.3 => Some(radius_m),
            _ => None,
        })
        .collect();
    assert_eq!(long.len(), 4, "{long:?}");
    for r in &long {
        assert!((0.05..=0.0708).contains(r), "{r}");
    }
    // Rounded faces never pair with one of their own faces in an interpretation, and real faces keep
    // a single part.
    for f in &cubesat.faces {
        assert!(!f.parts.is_empty());
        if f.parts.len() == 1 {
            assert_eq!(f.parts[0], f.face_id);
        }
    }
    // The deployed panel is flush with the body's +z face and touches it: each one's area bound
    // covers both.
    let area = |name: &str| {
        cubesat
            .faces
            .iter()
            .find(|f| f.name == name)
            .map(|f| (f.area_m2, f.coplanar_area_m2))
            .unwrap()
    };
    let (panel, panel_group) = area("panel.face");
    let (top, top_group) = area("body.+z");
    assert!((panel_group - (panel + top)).abs() < 1e-9, "{panel_group}");
    assert!((top_group - (panel + top)).abs() < 1e-9, "{top_group}");
    // The strut's end fittings are coplanar but 3 m apart: not merged.
    let strut = m.models().iter().find(|x| x.id == "truss_strut").unwrap();
    for f in strut
        .faces
        .iter()
        .filter(|f| f.name.starts_with("fitting") && f.parts.len() == 1)
    {
        assert!((f.coplanar_area_m2 - f.area_m2).abs() < 1e-9, "{}", f.name);
    }
    // A rounded edge's area bound also covers one end face (a segmented body edge of the cubesat at
    // 10 m takes in pixels of its -z end): body.+x+body.-y is 2 x 0.034 m² plus the 0.01 m² end.
    let edge = cubesat
        .faces
        .iter()
        .find(|f| f.parts.len() == 2 && f.name.contains("body.+x") && f.name.contains("body.-y"))
        .unwrap();
    assert!(
        (edge.coplanar_area_m2 - edge.area_m2 - 0.01).abs() < 1e-3,
        "{} {}",
        edge.area_m2,
        edge.coplanar_area_m2
    );
}
