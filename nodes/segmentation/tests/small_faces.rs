//! Small faces and creases (model_matching issue #5, 2026-12-16): a facet of 35-60 px whose fit
//! windows straddle its rims has fewer flat pixels than `min_surface_pixels`, and must still come
//! out as a surface (it is judged by its size after reclaiming its boundary); two perpendicular
//! faces of a small body joined through a few flat pixels at their crease must come out as two
//! planes, not one cylinder; true cylinders and spheres stay curved.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::synthetic::{Camera, Primitive, Rendered, Scene, render};
use segmentation::{Segmentation, SegmentationError, SegmentationParams, SurfaceModel, segment};
use std::collections::BTreeMap;

/// Pixels of each truth label (0 excluded).
fn truth_sizes(r: &Rendered) -> BTreeMap<u16, usize> {
    let mut m = BTreeMap::new();
    for &l in &r.labels {
        if l != 0 {
            *m.entry(l).or_insert(0) += 1;
        }
    }
    m
}

/// Overlap (truth label, surface id) -> pixels.
fn overlaps(r: &Rendered, seg: &Segmentation) -> BTreeMap<(u16, u16), usize> {
    let mut m = BTreeMap::new();
    for (k, &s) in seg.labels.iter().enumerate() {
        if s != 0 {
            *m.entry((r.labels[k], s)).or_insert(0) += 1;
        }
    }
    m
}

/// The surface that is a correct detection of truth face `face` at Hoover's tolerance T = 0.8
/// (at least 80 % of the face in it, at least 80 % of it on the face), if any.
fn detection(r: &Rendered, seg: &Segmentation, face: u16) -> Option<u16> {
    let truth = truth_sizes(r)[&face];
    let ov = overlaps(r, seg);
    seg.surfaces.iter().map(|s| s.id as u16).find(|&id| {
        let o = ov.get(&(face, id)).copied().unwrap_or(0);
        let size = seg.labels.iter().filter(|&&l| l == id).count();
        o * 5 >= truth * 4 && o * 5 >= size * 4
    })
}

/// A 0.6 x 0.4 x 0.14 m slab 4 m away, turned so that one of its 0.14 m sides (face 11) is a
/// 37-40 px facet beside two faces of 95-160 px (default 128 x 128 camera over 40 deg).
fn slab() -> Scene {
    let mut s = Scene::default();
    s.add_box(
        Vector3::new(0.0, 0.0, 4.0),
        Vector3::new(0.3, 0.2, 0.07),
        Rotation3::from_euler_angles(1.2, 0.4, 0.3),
        10,
    );
    s
}

#[test]
fn a_small_facet_beside_larger_faces_is_its_own_plane() {
    let p = SegmentationParams::default();
    let mut lost_by_flat_count = 0;
    for seed in 0..8u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = render(&slab(), &Camera::default(), &mut rng);
        let facet = truth_sizes(&r)[&11];
        assert!((35..=60).contains(&facet), "facet {facet} px");
        let seg = segment(&r.frame, &p).unwrap();
        let id = detection(&r, &seg, 11)
            .unwrap_or_else(|| panic!("seed {seed}: facet of {facet} px not detected"));
        let s = &seg.surfaces[id as usize - 1];
        let SurfaceModel::Plane { normal, .. } = s.fit.model else {
            panic!("seed {seed}: facet fitted as {:?}", s.fit.model);
        };
        // Normal noise of a least-squares plane through ~40 points 3.6 mm sigma spread over
        // 0.07 x 0.3 m: about 0.03 rad; 0.1 rad is over 3 sigma.
        let angle = normal.dot(&r.plane_normals[&11]).abs().min(1.0).acos();
        assert!(angle < 0.1, "seed {seed}: facet normal {angle} rad off");
        // No noise speck became a surface, nothing over-segmented: every surface has
        // min_surface_pixels and at least 80 % of its pixels on one face, a different face
        // for each.
        let ov = overlaps(&r, &seg);
        let mut faces = Vec::new();
        for s in &seg.surfaces {
            let id = s.id as u16;
            let size: usize = ov
                .iter()
                .filter(|((_, j), _)| *j == id)
                .map(|(_, n)| n)
                .sum();
            assert!(size >= p.min_surface_pixels as usize && s.pixel_count as usize == size);
            let (face, most) = ov
                .iter()
                .filter(|((_, j), _)| *j == id)
                .map(|((f, _), n)| (*f, *n))
                .max_by_key(|&(_, n)| n)
                .unwrap();
            assert!(
                most * 5 >= size * 4,
                "seed {seed}: surface {id} mixed: {ov:?}"
            );
            faces.push(face);
        }
        faces.sort_unstable();
        faces.dedup();
        assert_eq!(faces.len(), seg.surfaces.len(), "seed {seed}: {ov:?}");
        // The scene exercises the fault: judged by its flat core (the old rule, a core of
        // min_surface_pixels) the facet is lost.
        let old = SegmentationParams {
            min_core_pixels: p.min_surface_pixels,
            ..p.clone()
        };
        let seg_old = segment(&r.frame, &old).unwrap();
        lost_by_flat_count += usize::from(detection(&r, &seg_old, 11).is_none());
    }
    // Measured: lost in 8 of 8 seeds by the flat-core rule.
    assert!(lost_by_flat_count >= 4, "{lost_by_flat_count}");
}

/// The 256 x 256 scanner over 20 deg with 7 mm range noise (model_matching's synthetic scanner
/// at 10 m), looking at a 0.1 x 0.1 x 0.34 m body (a 3U cubesat) 10 m away.
fn cubesat_view(rotation: Rotation3<f64>, seed: u64) -> Rendered {
    let cam = Camera {
        width: 256,
        height: 256,
        fov_az_rad: 20f64.to_radians(),
        fov_el_rad: 20f64.to_radians(),
        sigma0_m: 0.007,
        sigma_per_m2: 0.0,
        ..Camera::default()
    };
    let mut s = Scene::default();
    s.add_box(
        Vector3::new(0.0, 0.0, 10.0),
        Vector3::new(0.05, 0.05, 0.17),
        rotation,
        10,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    render(&s, &cam, &mut rng)
}

/// Attitudes under which two long faces of the body are in view, 30-180 px each.
const CREASE_VIEWS: [(f64, f64, f64); 6] = [
    (4.51, 5.60, 2.92),
    (1.69, 0.40, 4.09),
    (1.74, 4.25, 1.15),
    (4.38, 3.96, 1.56),
    (4.87, 3.95, 0.10),
    (1.50, 4.22, 1.80),
];

#[test]
fn two_perpendicular_faces_at_a_faint_crease_are_two_planes_not_a_cylinder() {
    let p = SegmentationParams::default();
    let mut curved_without_refusal = 0;
    for (k, &(a, b, c)) in CREASE_VIEWS.iter().enumerate() {
        let r = cubesat_view(Rotation3::from_euler_angles(a, b, c), k as u64);
        let seg = segment(&r.frame, &p).unwrap();
        for s in &seg.surfaces {
            assert!(
                matches!(s.fit.model, SurfaceModel::Plane { .. }),
                "view {k}: a box fitted as {:?}",
                s.fit.model
            );
        }
        // The two largest faces are each detected, with normals within noise (7 mm over
        // 5 x 5 windows of 1.4 cm pixels, a face 7 px wide: a few degrees; 0.15 rad allows
        // the edge-most pixels).
        let sizes = truth_sizes(&r);
        let mut big: Vec<(u16, usize)> = sizes.into_iter().collect();
        big.sort_by_key(|&(_, n)| std::cmp::Reverse(n));
        for &(face, n) in &big[..2] {
            assert!(n >= 30, "view {k}: face {face} has {n} px");
            let id = detection(&r, &seg, face).unwrap_or_else(|| {
                panic!(
                    "view {k}: face {face} not detected: {:?}",
                    overlaps(&r, &seg)
                )
            });
            let normal = seg.surfaces[id as usize - 1].normal;
            let angle = normal.dot(&r.plane_normals[&face]).abs().min(1.0).acos();
            assert!(angle < 0.15, "view {k}: face {face} normal {angle} rad off");
        }
        let no_refusal = SegmentationParams {
            crease_spread_ratio: 0.0,
            ..p.clone()
        };
        let seg_old = segment(&r.frame, &no_refusal).unwrap();
        curved_without_refusal += usize::from(
            seg_old
                .surfaces
                .iter()
                .any(|s| !matches!(s.fit.model, SurfaceModel::Plane { .. })),
        );
    }
    // The views exercise the fault: without the refusal the faces are one cylinder (measured:
    // in 6 of 6).
    assert!(curved_without_refusal >= 3, "{curved_without_refusal}");
}

#[test]
fn a_small_cylinder_and_a_sphere_stay_curved() {
    // A 0.08 m tube 10 m away (12 px across, a few more than the cubesat body) and a 0.3 m ball 6 m away, each
    // alone in the 256 x 256 view: one surface of the right model and radius.
    let axis = Vector3::new(1.0, 0.3, 0.2).normalize();
    let cases = [
        Primitive::Cylinder {
            base: Vector3::new(0.0, 0.0, 10.0) - axis * 0.5,
            axis,
            radius_m: 0.08,
            length_m: 1.0,
            id: 1,
        },
        Primitive::Sphere {
            center: Vector3::new(0.1, -0.1, 6.0),
            radius_m: 0.3,
            id: 1,
        },
    ];
    let cam = Camera {
        width: 256,
        height: 256,
        fov_az_rad: 20f64.to_radians(),
        fov_el_rad: 20f64.to_radians(),
        sigma0_m: 0.003,
        sigma_per_m2: 0.0,
        ..Camera::default()
    };
    for (k, prim) in cases.into_iter().enumerate() {
        let truth_r = match prim {
            Primitive::Cylinder { radius_m, .. } | Primitive::Sphere { radius_m, .. } => radius_m,
            _ => unreachable!("the cases are cylinders and spheres"),
        };
        let scene = Scene {
            primitives: vec![prim],
        };
        for seed in 0..3u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let r = render(&scene, &cam, &mut rng);
            let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
            let id = detection(&r, &seg, 1).unwrap_or_else(|| {
                let models: Vec<_> = seg.surfaces.iter().map(|s| s.fit.model).collect();
                panic!(
                    "case {k} seed {seed}: not one surface: {:?} {models:?} ({} px)",
                    overlaps(&r, &seg),
                    truth_sizes(&r)[&1]
                )
            });
            let s = &seg.surfaces[id as usize - 1];
            let radius = match (k, s.fit.model) {
                (0, SurfaceModel::Cylinder { radius_m, .. })
                | (1, SurfaceModel::Sphere { radius_m, .. }) => radius_m,
                (_, m) => panic!("case {k} seed {seed}: fitted as {m:?}"),
            };
            // Radius noise of a fit to a few hundred points with 3 mm sigma: about 1 %;
            // 5 % allows the grazing rim.
            assert!(
                (radius - truth_r).abs() <= 0.05 * truth_r,
                "case {k} seed {seed}: radius {radius} m, truth {truth_r} m"
            );
        }
    }
}

#[test]
fn new_parameters_out_of_range_are_named() {
    let cases: Vec<(&str, SegmentationParams)> = vec![
        (
            "min_core_pixels",
            SegmentationParams {
                min_core_pixels: 2,
                ..Default::default()
            },
        ),
        (
            "min_core_pixels",
            SegmentationParams {
                min_core_pixels: 31,
                ..Default::default()
            },
        ),
        (
            "crease_spread_ratio",
            SegmentationParams {
                crease_spread_ratio: 0.5,
                ..Default::default()
            },
        ),
        (
            "crease_spread_ratio",
            SegmentationParams {
                crease_spread_ratio: f64::NAN,
                ..Default::default()
            },
        ),
    ];
    for (name, p) in cases {
        match p.validate() {
            Err(SegmentationError::Parameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}
