//! Laws: fit covariances against Monte Carlo, exact recovery without noise, the Hoover
//! classification on constructed label images, and (proptest) segments partition the valid
//! pixels.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use segmentation::eval::hoover_metrics;
use segmentation::fit::{FitData, SurfaceModel, fit_cylinder, fit_plane, fit_sphere};
use segmentation::local::{smallest_eigen, smallest_eigen_fast};
use segmentation::synthetic::{Camera, Scene, render};
use segmentation::{SegmentationParams, segment};
use std::collections::BTreeMap;

/// Points of a patch of the plane z = 3 + 0.3 x seen from the origin, noise along the rays.
fn plane_patch(rng: &mut ChaCha8Rng, sigma: f64) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let (mut pts, mut rays) = (Vec::new(), Vec::new());
    for i in 0..20 {
        for j in 0..20 {
            let (x, y) = (-0.5 + 0.05 * j as f64, -0.5 + 0.05 * i as f64);
            let p = Vector3::new(x, y, 3.0 + 0.3 * x);
            let d = p.normalize();
            let e: f64 = StandardNormal.sample(rng);
            pts.push(p + d * (sigma * e));
            rays.push(d);
        }
    }
    (pts, rays)
}

#[test]
fn plane_covariance_matches_monte_carlo() {
    let sigma = 0.005;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let truth: Vector3<f64> = Vector3::new(0.3, 0.0, -1.0).normalize();
    let (mut sum_err2, mut sum_pred, mut sum_d2, mut sum_pred_d) = (0.0, 0.0, 0.0, 0.0);
    let trials = 300;
    for _ in 0..trials {
        let (pts, rays) = plane_patch(&mut rng, sigma);
        let sig = vec![sigma; pts.len()];
        let f = fit_plane(&FitData {
            points: &pts,
            rays: &rays,
            sigmas: &sig,
            floor_m: 0.0,
        })
        .unwrap();
        let SurfaceModel::Plane { normal, offset_m } = f.model else {
            unreachable!()
        };
        let n_true = if truth.dot(&normal) > 0.0 {
            truth
        } else {
            -truth
        };
        sum_err2 += (normal - n_true).norm_squared();
        sum_pred += (0..3).map(|k| f.covariance[(k, k)]).sum::<f64>();
        let d_true = n_true.dot(&Vector3::new(0.0, 0.0, 3.0));
        sum_d2 += (offset_m - d_true).powi(2);
        sum_pred_d += f.covariance[(3, 3)];
    }
    // Sample mean of a chi-square over 300 trials: within ~15% of its expectation.
    let ratio = sum_err2 / sum_pred;
    assert!(
        (ratio - 1.0).abs() < 0.2,
        "normal error / predicted = {ratio}"
    );
    let ratio_d = sum_d2 / sum_pred_d;
    assert!(
        (ratio_d - 1.0).abs() < 0.25,
        "offset error / predicted = {ratio_d}"
    );
}

#[test]
fn noiseless_cylinder_and_sphere_are_recovered_exactly() {
    let axis = Vector3::new(0.2, 1.0, 0.1).normalize();
    let centre = Vector3::new(0.1, 0.0, 2.0);
    let b1 = axis.cross(&Vector3::z()).normalize();
    let b2 = axis.cross(&b1);
    let (mut pts, mut normals) = (Vec::new(), Vec::new());
    for k in 0..30 {
        for t in 0..10 {
            // The half facing the sensor (towards -z).
            let phi = -1.2 + 2.4 * k as f64 / 29.0;
            let radial = b2 * phi.cos() + b1 * phi.sin();
            let radial = if radial.z > 0.0 { -radial } else { radial };
            pts.push(centre + axis * (-0.3 + 0.06 * t as f64) + radial * 0.15);
            normals.push(radial);
        }
    }
    let rays: Vec<_> = pts.iter().map(|p| p.normalize()).collect();
    let sig = vec![0.001; pts.len()];
    let data = FitData {
        points: &pts,
        rays: &rays,
        sigmas: &sig,
        floor_m: 0.0,
    };
    let c = fit_cylinder(&data, &normals, 10.0, 50).unwrap();
    let SurfaceModel::Cylinder {
        axis: a,
        point,
        radius_m,
    } = c.model
    else {
        unreachable!()
    };
    assert!(
        (radius_m - 0.15).abs() < 1e-7 && a.dot(&axis).abs() > 1.0 - 1e-10,
        "{:?}",
        c.model
    );
    let w = point - centre;
    assert!((w - axis * w.dot(&axis)).norm() < 1e-7);
    assert!(c.rms_m < 1e-8);

    let sc = Vector3::new(-0.2, 0.1, 3.0);
    let sp: Vec<_> = (0..400)
        .map(|k| {
            let (th, ph) = (
                0.6 * ((k % 20) as f64 / 19.0 - 0.5),
                0.6 * ((k / 20) as f64 / 19.0 - 0.5),
            );
            sc + Rotation3::from_euler_angles(th, ph, 0.0) * Vector3::new(0.0, 0.0, -0.4)
        })
        .collect();
    let rays: Vec<_> = sp.iter().map(|p| p.normalize()).collect();
    let sig = vec![0.001; sp.len()];
    let s = fit_sphere(
        &FitData {
            points: &sp,
            rays: &rays,
            sigmas: &sig,
            floor_m: 0.0,
        },
        10.0,
        50,
    )
    .unwrap();
    let SurfaceModel::Sphere { center, radius_m } = s.model else {
        unreachable!()
    };
    assert!((center - sc).norm() < 1e-7 && (radius_m - 0.4).abs() < 1e-7);
}

#[test]
fn closed_form_eigen_matches_nalgebra() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let m = nalgebra::Matrix3::<f64>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let a = m * m.transpose();
        let (l3, _, v) = smallest_eigen(
            a[(0, 0)],
            a[(0, 1)],
            a[(0, 2)],
            a[(1, 1)],
            a[(1, 2)],
            a[(2, 2)],
        );
        let eig = a.symmetric_eigen();
        let lmin = eig.eigenvalues.min();
        assert!((l3 - lmin).abs() < 1e-9 * eig.eigenvalues.max());
        assert!((a * v - v * l3).norm() < 1e-7 * eig.eigenvalues.max());
    }
    // The fast inverse iteration on plane-like scatter (one small, well separated eigenvalue).
    for _ in 0..200 {
        let r = nalgebra::Rotation3::from_scaled_axis(Vector3::from_fn(|_, _| {
            StandardNormal.sample(&mut rng)
        }));
        let d = nalgebra::Matrix3::from_diagonal(&Vector3::new(2e-3, 1e-3, 1e-6));
        let a = r * d * r.transpose();
        let guess = (r * Vector3::new(0.3, -0.2, 1.0)).normalize();
        let (l3, l2, v) = smallest_eigen_fast(
            a[(0, 0)],
            a[(0, 1)],
            a[(0, 2)],
            a[(1, 1)],
            a[(1, 2)],
            a[(2, 2)],
            &guess,
        )
        .unwrap();
        assert!((l3 - 1e-6).abs() < 1e-9, "{l3}");
        assert!((l2 - 1e-3).abs() < 1e-9, "{l2}");
        assert!(v.dot(&(r * Vector3::z())).abs() > 1.0 - 1e-9);
    }
}

fn img(rows: &[&str]) -> Vec<u16> {
    rows.iter()
        .flat_map(|r| {
            r.bytes()
                .map(|b| if b == b'.' { 0 } else { (b - b'0') as u16 })
        })
        .collect()
}

#[test]
fn hoover_classifies_constructed_cases() {
    let gt = img(&[
        "1111122222",
        "1111122222",
        "1111133333",
        "1111133333",
        "4444444444",
    ]);
    // 1 correct, 2 over-segmented into 2 and 5, 3 and 4 merged into 6 (under), 4... see below.
    let seg = img(&[
        "1111122555",
        "1111122555",
        "1111166666",
        "1111166666",
        "6666666666",
    ]);
    let h = hoover_metrics(&seg, &gt, 0.8, 0.0, &BTreeMap::new(), &BTreeMap::new());
    assert_eq!(h.all.correct, 1);
    assert_eq!(h.all.over_segmented, 1);
    assert_eq!(h.all.under_segmented, 1);
    assert_eq!(h.all.missed, 0);
    assert_eq!(h.all.noise, 0);
    // Missed and noise.
    let seg = img(&[
        "1111100000",
        "1111100000",
        "1111100000",
        "1111100000",
        "0000000007",
    ]);
    let h = hoover_metrics(&seg, &gt, 0.8, 0.0, &BTreeMap::new(), &BTreeMap::new());
    assert_eq!(h.all.correct, 1);
    assert_eq!(h.all.missed, 3);
    assert_eq!(h.all.noise, 1);
    // Large-region filter: only region 1 (20 px of 50) is above 30%.
    let h = hoover_metrics(&gt, &gt, 0.8, 0.3, &BTreeMap::new(), &BTreeMap::new());
    assert_eq!(h.large.ground_truth_regions, 1);
    assert_eq!(h.large_correct_fraction, 1.0);
    // Normal error.
    let gn: BTreeMap<u16, Vector3<f64>> = [(1, Vector3::z())].into();
    let sn: BTreeMap<u16, Vector3<f64>> =
        [(1, Vector3::new(0.0, 0.01f64.sin(), 0.01f64.cos()))].into();
    let h = hoover_metrics(&gt, &gt, 0.8, 0.0, &gn, &sn);
    assert!((h.mean_normal_error_rad - 0.01).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn segments_partition_the_valid_pixels(
        seed in 0u64..1000,
        roll in -1.5f64..1.5, pitch in -1.5f64..1.5, yaw in -1.5f64..1.5,
        x in -0.8f64..0.8, depth in 2.5f64..5.0, half in 0.2f64..0.8,
    ) {
        let mut scene = Scene::box_on_wall();
        scene.primitives.truncate(1);
        scene.add_box(Vector3::new(x, 0.2, depth), Vector3::new(half, 0.7 * half, 1.2 * half), Rotation3::from_euler_angles(roll, pitch, yaw), 10);
        let cam = Camera { width: 64, height: 64, ..Camera::default() };
        let r = render(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(seed));
        let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
        let valid = |k: usize| r.frame.range_m[k].is_finite();
        let mut counts = vec![0u32; seg.surfaces.len() + 1];
        for (k, &l) in seg.labels.iter().enumerate() {
            prop_assert!(l == 0 || valid(k), "labelled pixel {} has no return", k);
            prop_assert!((l as usize) <= seg.surfaces.len());
            counts[l as usize] += 1;
        }
        for s in &seg.surfaces {
            prop_assert_eq!(s.pixel_count, counts[s.id as usize]);
            prop_assert!(s.pixel_count >= SegmentationParams::default().min_surface_pixels);
        }
        let labelled: u32 = counts[1..].iter().sum();
        let unlabelled_valid = (0..seg.labels.len()).filter(|&k| valid(k) && seg.labels[k] == 0).count() as u32;
        prop_assert_eq!(labelled + unlabelled_valid, seg.valid_pixels);
        prop_assert!(seg.noise_pixels <= unlabelled_valid);
        for e in &seg.edges {
            prop_assert!(e.surface_a < e.surface_b);
        }
    }
}
