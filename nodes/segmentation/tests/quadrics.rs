//! General quadrics (the last order of the variable-order fits): a deep dish antenna and a cone
//! frustum, which neither a plane, a cylinder nor a sphere explains, are each found as one
//! quadric surface with their geometry; without quadrics they shatter into facets.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::synthetic::{Camera, Primitive, Rendered, Scene, render};
use segmentation::{Segmentation, SegmentationParams, SurfaceModel, segment};

fn camera() -> Camera {
    Camera {
        width: 256,
        height: 256,
        fov_az_rad: 20f64.to_radians(),
        fov_el_rad: 20f64.to_radians(),
        ..Camera::default()
    }
}

/// The scanner's noise at short range (about 0.9 mm at 6 m).
fn quiet_camera() -> Camera {
    Camera {
        sigma0_m: 0.0005,
        sigma_per_m2: 1e-5,
        ..camera()
    }
}

fn run(primitive: Primitive, seed: u64, fit_quadrics: bool) -> (Rendered, Segmentation) {
    run_with(primitive, &camera(), seed, fit_quadrics)
}

fn run_with(
    primitive: Primitive,
    cam: &Camera,
    seed: u64,
    fit_quadrics: bool,
) -> (Rendered, Segmentation) {
    let scene = Scene {
        primitives: vec![primitive],
    };
    let r = render(&scene, cam, &mut ChaCha8Rng::seed_from_u64(seed));
    let params = SegmentationParams {
        fit_quadrics,
        ..SegmentationParams::default()
    };
    let seg = segment(&r.frame, &params).unwrap();
    (r, seg)
}

/// The surface covering most of the truth's pixels, and the fraction of them it covers.
fn best_surface(r: &Rendered, seg: &Segmentation) -> (usize, f64) {
    let truth = r.labels.iter().filter(|&&l| l == 1).count();
    let (k, overlap) = seg
        .surfaces
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let o = seg
                .labels
                .iter()
                .zip(&r.labels)
                .filter(|&(&a, &b)| u32::from(a) == s.id && b == 1)
                .count();
            (k, o)
        })
        .max_by_key(|&(_, o)| o)
        .unwrap();
    (k, overlap as f64 / truth as f64)
}

/// The quadratic form A and linear part L of the frame's coefficients [a..j] of `Surface.msg`.
fn quadratic_form(p: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    (
        Matrix3::new(
            p[0],
            p[3] / 2.0,
            p[5] / 2.0,
            p[3] / 2.0,
            p[1],
            p[4] / 2.0,
            p[5] / 2.0,
            p[4] / 2.0,
            p[2],
        ),
        Vector3::new(p[6], p[7], p[8]),
    )
}

/// Eigenvalues ascending by |value| with their unit eigenvectors.
fn eigen(a: &Matrix3<f64>) -> Vec<(f64, Vector3<f64>)> {
    let e = a.symmetric_eigen();
    let mut v: Vec<(f64, Vector3<f64>)> = (0..3)
        .map(|k| (e.eigenvalues[k], e.eigenvectors.column(k).into_owned()))
        .collect();
    v.sort_by(|x, y| x.0.abs().total_cmp(&y.0.abs()));
    v
}

fn dish(focal_length_m: f64) -> (Primitive, Vector3<f64>) {
    let axis = Rotation3::from_euler_angles(0.3, -0.25, 0.0) * -Vector3::z();
    (
        Primitive::Paraboloid {
            vertex: Vector3::new(0.0, 0.0, 6.0),
            axis,
            focal_length_m,
            rim_radius_m: 0.6,
            id: 1,
        },
        axis,
    )
}

/// A dish antenna (f/D = 0.25, 1.2 m across, 6 m away, its axis 22 deg off the line of
/// sight) at short-range noise: one quadric surface; from its parameters, a paraboloid (one
/// vanishing eigenvalue of the quadratic form, the other two equal) with the true axis and
/// focal length. (At the default 3.6 mm noise of 6 m the best sphere, radius 0.75 m, stays
/// within `model_accept_factor` of the noise, and the lower order is kept: see the next test.)
///
/// Tolerances: 0.9 mm noise over ~17000 points and a 0.3 m sag fix the curvature to ~1e-4
/// relative (sigma / sag / sqrt(N), times a few for the 9 parameters; measured: f within 0.04 %,
/// axis within 0.007 deg, circularity 2e-4); the bounds of 0.5 % on f, 0.2 deg on the axis and
/// 1 % on the circularity leave room for the slight bias of the first-order distance.
#[test]
fn dish_is_one_paraboloid_with_its_focal_length() {
    let f = 0.3;
    let (prim, axis) = dish(f);
    for seed in 0..3 {
        let (r, seg) = run_with(prim.clone(), &quiet_camera(), seed, true);
        let (k, covered) = best_surface(&r, &seg);
        let s = &seg.surfaces[k];
        assert!(covered >= 0.98, "seed {seed}: covers {covered}");
        assert!(
            matches!(s.fit.model, SurfaceModel::Quadric { .. }),
            "seed {seed}: {:?}",
            s.fit.model
        );
        assert!(
            s.fit
                .accepted(SegmentationParams::default().model_accept_factor)
        );
        let p = s.fit.model.parameters();
        assert_eq!(p.len(), 10);
        assert_eq!(s.fit.covariance.shape(), (10, 10));
        assert!((p.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
        let (a, l) = quadratic_form(&p);
        let e = eigen(&a);
        let lambda = 0.5 * (e[1].0 + e[2].0);
        // A third eigenvalue mu adds mu h^2 over the 0.3 m sag, against lambda rho^2 over the
        // 0.6 m rim: it moves the surface by ~ |mu / lambda| x 0.075 m; 1 % of lambda is 0.75 mm,
        // within one sigma of a point's noise (the paraboloid is then determined as well as
        // the data allow).
        assert!(
            e[0].0.abs() < 1e-2 * lambda.abs(),
            "seed {seed}: eigenvalues {:?}",
            e.iter().map(|x| x.0).collect::<Vec<_>>()
        );
        let circ = (e[1].0 / e[2].0 - 1.0).abs();
        // Focal length from the curvature at the vertex: the normal curvature of q = 0 is
        // e^T (2A) e / |grad q|, 2 |lambda| / |grad q| across the axis, and 1 / (2f) at the
        // vertex of a paraboloid (grad q = 2 A x + L there).
        let vertex = s.fit.model.project(&Vector3::new(0.0, 0.0, 6.0));
        let f_hat = (a * vertex * 2.0 + l).norm() / (4.0 * lambda.abs());
        let axis_err = e[0].1.dot(&axis).abs().min(1.0).acos().to_degrees();
        println!("seed {seed}: f {f_hat:.5} circularity {circ:.5} axis {axis_err:.4} deg");
        assert!(circ < 0.01, "seed {seed}: circularity {circ}");
        assert!(
            (f_hat - f).abs() < 0.005 * f,
            "seed {seed}: f {f_hat} vs {f}"
        );
        assert!(axis_err < 0.2, "seed {seed}: axis off by {axis_err} deg");
        // The normal at the centroid faces the sensor (the concave side is seen).
        assert!(s.normal.dot(&s.centroid) < 0.0);
    }
}

/// Variable order: the same dish without quadrics is no single surface; at the default (3.6 mm)
/// noise its best sphere explains it within `model_accept_factor`, and the lower order wins.
#[test]
fn dish_without_quadrics_or_in_more_noise_is_no_quadric() {
    let (prim, _) = dish(0.3);
    let (r, seg) = run_with(prim.clone(), &quiet_camera(), 0, false);
    let (_, covered) = best_surface(&r, &seg);
    assert!(
        covered < 0.9,
        "without quadrics one surface covers {covered}"
    );
    let (r, seg) = run(prim, 0, true);
    let (k, covered) = best_surface(&r, &seg);
    assert!(covered >= 0.98, "covers {covered}");
    assert!(
        matches!(seg.surfaces[k].fit.model, SurfaceModel::Sphere { .. }),
        "{:?}",
        seg.surfaces[k].fit.model
    );
}

fn cone() -> (Primitive, Vector3<f64>) {
    let axis = Rotation3::from_euler_angles(0.2, 0.0, 0.1) * Vector3::x();
    (
        Primitive::Cone {
            apex: Vector3::new(-0.8, 0.1, 6.0),
            axis,
            half_angle_rad: 20f64.to_radians(),
            near_m: 0.4,
            far_m: 1.6,
            id: 1,
        },
        axis,
    )
}

/// A cone frustum seen from the side (a nozzle, 20 deg half angle): one quadric surface whose
/// quadratic form has two equal eigenvalues and one of the other sign, tan^2 of the half angle
/// their ratio, its eigenvector the axis. Without quadrics it shatters into planar facets.
///
/// Tolerances: at 3-4 mm noise over ~14000 points on a 1.2 m frustum the opening is fixed to
/// a few hundredths of a degree (measured: half angle within 0.025 deg, axis within 0.03 deg,
/// the pair equal to 0.2 %); the bounds are 0.2 deg and 1 %.
#[test]
fn cone_is_one_quadric_with_its_half_angle() {
    let (prim, axis) = cone();
    for seed in 0..3 {
        let (r, seg) = run(prim.clone(), seed, true);
        let (k, covered) = best_surface(&r, &seg);
        let s = &seg.surfaces[k];
        assert!(covered >= 0.98, "seed {seed}: covers {covered}");
        assert!(matches!(s.fit.model, SurfaceModel::Quadric { .. }));
        let (a, _) = quadratic_form(&s.fit.model.parameters());
        let e = a.symmetric_eigen();
        let mut ev: Vec<(f64, Vector3<f64>)> = (0..3)
            .map(|k| (e.eigenvalues[k], e.eigenvectors.column(k).into_owned()))
            .collect();
        // The eigenvalue whose sign differs from the other two.
        ev.sort_by(|x, y| x.0.total_cmp(&y.0));
        let (odd, pair) = if ev[1].0 > 0.0 {
            (ev[0], (ev[1].0, ev[2].0))
        } else {
            (ev[2], (ev[0].0, ev[1].0))
        };
        let perp = 0.5 * (pair.0 + pair.1);
        let half = (-odd.0 / perp).sqrt().atan().to_degrees();
        let axis_err = odd.1.dot(&axis).abs().min(1.0).acos().to_degrees();
        println!("seed {seed}: half angle {half:.4} deg, axis {axis_err:.4} deg, pair {pair:?}");
        assert!((half - 20.0).abs() < 0.2, "seed {seed}: half angle {half}");
        assert!(axis_err < 0.2, "seed {seed}: axis off by {axis_err} deg");
        assert!(
            ((pair.0 - pair.1) / perp).abs() < 0.01,
            "seed {seed}: {pair:?}"
        );
    }
    let (r, seg) = run(prim, 0, false);
    let (_, covered) = best_surface(&r, &seg);
    assert!(
        covered < 0.9,
        "without quadrics one surface covers {covered}"
    );
}

/// In the feature map a quadric is `TYPE_QUADRIC` with its ten frame coefficients (which vanish
/// on the surface's points: its boundary and centroid) and their 10 x 10 covariance.
#[test]
fn quadric_in_the_feature_map() {
    let (prim, _) = cone();
    let (_, seg) = run(prim, 0, true);
    let map = seg.to_feature_map();
    let s = map
        .surfaces
        .iter()
        .find(|s| s.r#type == fts_msgs::msg::Surface::TYPE_QUADRIC)
        .unwrap();
    assert_eq!(s.parameters.len(), 10);
    assert_eq!(s.parameter_covariance.len(), 100);
    let p = &s.parameters;
    let value = |x: f64, y: f64, z: f64| {
        p[0] * x * x
            + p[1] * y * y
            + p[2] * z * z
            + p[3] * x * y
            + p[4] * y * z
            + p[5] * x * z
            + p[6] * x
            + p[7] * y
            + p[8] * z
            + p[9]
    };
    // The gradient's scale: a value of |grad| x 1 mm is 1 mm off the surface.
    let grad = |x: f64, y: f64, z: f64| {
        Vector3::new(
            2.0 * p[0] * x + p[3] * y + p[5] * z + p[6],
            2.0 * p[1] * y + p[3] * x + p[4] * z + p[7],
            2.0 * p[2] * z + p[4] * y + p[5] * x + p[8],
        )
        .norm()
    };
    for b in s.boundary.iter().chain(std::iter::once(&s.centroid)) {
        let d = value(b.x, b.y, b.z) / grad(b.x, b.y, b.z);
        assert!(d.abs() < 1e-6, "{b:?} is {d} m off the quadric");
    }
    let c = &s.parameter_covariance;
    for i in 0..10 {
        assert!(c[i * 10 + i] >= 0.0);
        for j in 0..10 {
            assert!(
                (c[i * 10 + j] - c[j * 10 + i]).abs() <= 1e-12 * (c[i * 10 + i] + c[j * 10 + j])
            );
        }
    }
}
