//! Surfaces, curved surfaces, edges, vertices and the egocentric correction on synthetic
//! scenes with exactly known geometry.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::eval::hoover_metrics;
use segmentation::synthetic::{Camera, Primitive, Rendered, Scene, render};
use segmentation::{EdgeKind, Segmentation, SegmentationParams, SurfaceModel, segment};
use std::collections::BTreeMap;

fn normals(seg: &Segmentation) -> BTreeMap<u16, Vector3<f64>> {
    seg.surfaces
        .iter()
        .map(|s| (s.id as u16, s.normal))
        .collect()
}

fn run(scene: &Scene, cam: &Camera, seed: u64) -> (Rendered, Segmentation) {
    let r = render(scene, cam, &mut ChaCha8Rng::seed_from_u64(seed));
    let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
    (r, seg)
}

#[test]
fn box_on_wall_every_face_one_surface_normals_within_noise() {
    for seed in 0..4 {
        let (r, seg) = run(&Scene::box_on_wall(), &Camera::default(), seed);
        let h = hoover_metrics(
            &seg.labels,
            &r.labels,
            0.8,
            0.01,
            &r.plane_normals,
            &normals(&seg),
        );
        assert_eq!(
            h.all.correct, h.all.ground_truth_regions,
            "seed {seed}: {h:?}"
        );
        assert_eq!(h.all.noise, 0);
        for &(gt, sid) in &h.correct_pairs {
            let s = &seg.surfaces[sid as usize - 1];
            let SurfaceModel::Plane { normal, .. } = s.fit.model else {
                panic!("face {gt} not a plane")
            };
            // Normal error against the covariance of the fit: the tangent-plane variance is the
            // trace of the normal block; 4 sigma (chi-square 2 dof: p ~ 3e-4).
            let cov_n: f64 = (0..3).map(|k| s.fit.covariance[(k, k)]).sum();
            let err = normal.dot(&r.plane_normals[&gt]).clamp(-1.0, 1.0).acos();
            assert!(
                err <= 4.0 * cov_n.sqrt(),
                "seed {seed} face {gt}: normal error {err} vs predicted sd {}",
                cov_n.sqrt()
            );
        }
        // Each visible box face is 1.2 m x 1.2 m, fully visible.
        for &(gt, sid) in &h.correct_pairs {
            if gt >= 10 {
                let a = seg.surfaces[sid as usize - 1].area_m2;
                assert!(
                    (a - 1.44).abs() < 0.06 * 1.44,
                    "seed {seed} face {gt} area {a}"
                );
            }
        }
        // Three convex roofs between box faces at 90 deg, three steps where the box occludes the
        // wall, and one vertex: the box corner nearest the sensor.
        let roofs: Vec<_> = seg
            .edges
            .iter()
            .filter(|e| e.kind == EdgeKind::ConvexRoof)
            .collect();
        let steps: Vec<_> = seg
            .edges
            .iter()
            .filter(|e| e.kind == EdgeKind::OccludingStep)
            .collect();
        assert_eq!(roofs.len(), 3, "seed {seed}: {:?}", seg.edges);
        assert_eq!(steps.len(), 3);
        for e in &roofs {
            assert!((e.dihedral_angle_rad - std::f64::consts::FRAC_PI_2).abs() < 0.02);
        }
        let wall = seg.labels[5 * 128 + 5] as u32;
        for e in &steps {
            assert_ne!(e.occluding_surface, wall, "the wall occludes nothing");
            assert!(e.surface_a == wall || e.surface_b == wall);
        }
        assert_eq!(seg.vertices.len(), 1);
        let v = &seg.vertices[0];
        // True corner: the box vertex with the smallest range.
        let rot = Rotation3::from_euler_angles(0.5, 0.6, 0.2);
        let corner = (0..8)
            .map(|k| {
                let s = Vector3::new(
                    [-1.0, 1.0][k & 1],
                    [-1.0, 1.0][(k >> 1) & 1],
                    [-1.0, 1.0][(k >> 2) & 1],
                );
                Vector3::new(0.0, 0.0, 4.5) + rot * (s * 0.6)
            })
            .min_by(|a: &Vector3<f64>, b: &Vector3<f64>| a.norm().total_cmp(&b.norm()))
            .unwrap();
        let err = v.position - corner;
        let mahal = err.dot(&(v.covariance.try_inverse().unwrap() * err));
        assert!(
            err.norm() < 0.01 && mahal < 16.3,
            "seed {seed}: vertex off by {} m, chi2 {mahal}",
            err.norm()
        );
        // The adjacency graph is symmetric.
        for s in &seg.surfaces {
            for &a in &s.adjacent_surface_ids {
                assert!(
                    seg.surfaces[a as usize - 1]
                        .adjacent_surface_ids
                        .contains(&s.id)
                );
            }
        }
    }
}

fn strut_scene(radius: f64) -> Scene {
    // A 3 m strut 2.5 m away, its axis tilted in the image plane.
    let axis = Vector3::new(1.0, 0.3, 0.15).normalize();
    Scene {
        primitives: vec![Primitive::Cylinder {
            base: Vector3::new(0.0, 0.0, 2.5) - axis * 1.5,
            axis,
            radius_m: radius,
            length_m: 3.0,
            id: 1,
        }],
    }
}

#[test]
fn strut_is_one_cylinder_with_radius_within_2_percent() {
    for (seed, radius) in [(0u64, 0.08), (1, 0.12), (2, 0.25)] {
        let (r, seg) = run(
            &strut_scene(radius),
            &Camera {
                width: 160,
                height: 120,
                fov_az_rad: 0.8,
                fov_el_rad: 0.6,
                ..Camera::default()
            },
            seed,
        );
        assert_eq!(
            seg.surfaces.len(),
            1,
            "radius {radius}: {} surfaces",
            seg.surfaces.len()
        );
        let s = &seg.surfaces[0];
        let SurfaceModel::Cylinder {
            axis,
            radius_m,
            point,
        } = s.fit.model
        else {
            panic!("radius {radius}: not a cylinder: {:?}", s.fit.model)
        };
        assert!(
            (radius_m - radius).abs() <= 0.02 * radius,
            "radius {radius_m} vs {radius}"
        );
        let true_axis = Vector3::new(1.0, 0.3, 0.15).normalize();
        assert!(axis.dot(&true_axis).abs() > 0.999, "axis {axis:?}");
        // The axis passes through the strut's centre line.
        let w = point - Vector3::new(0.0, 0.0, 2.5);
        assert!((w - true_axis * w.dot(&true_axis)).norm() < 0.01);
        // The radius sigma from the covariance explains the error.
        let sd_r = s.fit.covariance[(6, 6)].sqrt();
        assert!(
            (radius_m - radius).abs() < 5.0 * sd_r + 1e-4,
            "radius error vs sd {sd_r}"
        );
        let h = hoover_metrics(
            &seg.labels,
            &r.labels,
            0.8,
            0.01,
            &BTreeMap::new(),
            &BTreeMap::new(),
        );
        assert_eq!(h.all.correct, 1, "radius {radius}: {h:?}");
    }
}

#[test]
fn sphere_is_one_sphere() {
    let scene = Scene {
        primitives: vec![Primitive::Sphere {
            center: Vector3::new(0.1, -0.1, 3.0),
            radius_m: 0.5,
            id: 1,
        }],
    };
    let (_, seg) = run(&scene, &Camera::default(), 9);
    assert_eq!(seg.surfaces.len(), 1);
    let SurfaceModel::Sphere { center, radius_m } = seg.surfaces[0].fit.model else {
        panic!("{:?}", seg.surfaces[0].fit.model)
    };
    assert!((radius_m - 0.5).abs() < 0.01, "radius {radius_m}");
    assert!((center - Vector3::new(0.1, -0.1, 3.0)).norm() < 0.01);
}

#[test]
fn cylinder_next_to_plane_stays_separate() {
    // A tank (cylinder) in front of a wall: one cylinder, one plane, an occluding step.
    let scene = Scene {
        primitives: vec![
            Primitive::Cylinder {
                base: Vector3::new(0.0, -2.0, 3.0),
                axis: Vector3::y(),
                radius_m: 0.4,
                length_m: 4.0,
                id: 2,
            },
            Primitive::Quad {
                corner: Vector3::new(-5.0, -5.0, 5.0),
                u: Vector3::new(10.0, 0.0, 0.0),
                v: Vector3::new(0.0, 10.0, 0.0),
                id: 1,
            },
        ],
    };
    let (r, seg) = run(&scene, &Camera::default(), 11);
    let h = hoover_metrics(
        &seg.labels,
        &r.labels,
        0.8,
        0.01,
        &r.plane_normals,
        &normals(&seg),
    );
    assert_eq!(h.all.correct, 2, "{h:?}");
    let kinds: Vec<u8> = seg
        .surfaces
        .iter()
        .map(|s| s.fit.model.dof() as u8)
        .collect();
    assert!(kinds.contains(&3) && kinds.contains(&5), "{kinds:?}");
    assert!(seg.edges.iter().all(|e| e.kind == EdgeKind::OccludingStep));
}

fn rotating_camera() -> Camera {
    // 0.1 s scan while the platform turns 0.5 rad/s about its vertical and 0.3 rad/s about its
    // lateral axis: the last row is rotated 0.058 rad from the first.
    Camera {
        platform_rate_rad_s: Vector3::new(0.3, 0.5, 0.0),
        ..Camera::default()
    }
}

#[test]
fn platform_rotation_with_correction_keeps_surfaces_planar() {
    let (r, seg) = run(&Scene::box_on_wall(), &rotating_camera(), 21);
    let h = hoover_metrics(
        &seg.labels,
        &r.labels,
        0.8,
        0.01,
        &r.plane_normals,
        &normals(&seg),
    );
    assert_eq!(h.all.correct, h.all.ground_truth_regions, "{h:?}");
    for s in &seg.surfaces {
        assert!(matches!(s.fit.model, SurfaceModel::Plane { .. }));
        assert!(
            s.fit.rms_m < 1.5 * s.fit.expected_rms_m,
            "rms {} vs {}",
            s.fit.rms_m,
            s.fit.expected_rms_m
        );
    }
    assert!(h.max_normal_error_rad < 0.005, "{h:?}");
}

#[test]
fn platform_rotation_without_correction_breaks_planarity() {
    let mut r = render(
        &Scene::box_on_wall(),
        &rotating_camera(),
        &mut ChaCha8Rng::seed_from_u64(21),
    );
    // Drop the recorded attitude: rows are back-projected as if the platform had not moved.
    for q in &mut r.frame.row_reference_from_scanner {
        *q = nalgebra::UnitQuaternion::identity();
    }
    let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
    let wall_px = r.labels.iter().filter(|&&l| l == 1).count();
    let planar_wall = seg.surfaces.iter().any(|s| {
        matches!(s.fit.model, SurfaceModel::Plane { .. })
            && s.pixel_count as usize >= wall_px * 8 / 10
    });
    assert!(
        !planar_wall,
        "the uncorrected wall must not come out as one plane"
    );
}
