//! Frame-level physics: noise statistics against the model, gating, motion distortion against a
//! brute-force reference, platform-attitude correction, labels, retro-reflectors, determinism.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use nalgebra::{Point3, Vector3};
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};

fn params(w: u32, h: u32) -> ScannerParams {
    ScannerParams {
        width: w,
        height: h,
        ..ScannerParams::default()
    }
}

#[test]
fn range_error_sample_sigma_matches_the_model() {
    let sc = scene(
        "sigma",
        &[("wall", &wall_model(0.3))],
        &wall_scenario(12.0, ""),
    );
    let mut p = params(256, 256);
    p.modulation.mode = "approach".into();
    // Weaken the link so the noise is well above the f32 resolution of the image.
    p.radiometry.laser_power_w = 0.01;
    let mut sim = Simulator::new(p, sc).unwrap();
    let f = sim.generate(0.0);
    let mut z = Vec::new();
    let mut err = Vec::new();
    let mut sig = Vec::new();
    for k in 0..f.range_m.len() {
        if !f.range_m[k].is_nan() {
            let e = f.range_m[k] as f64 - f.true_range_m[k] as f64;
            z.push(e / f.range_sigma_m[k] as f64);
            err.push(e);
            sig.push(f.range_sigma_m[k] as f64);
        }
    }
    assert_eq!(z.len(), 65536, "the wall fills the frame");
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let sd = (z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // Standard error of a sample σ over 65536 draws is 0.28 %; allow 2 %.
    eprintln!(
        "range error: sample σ / model σ = {sd:.4}, mean {mean:.4} σ over {} pixels",
        z.len()
    );
    assert!((sd - 1.0).abs() < 0.02, "normalised error σ = {sd}");
    assert!(mean.abs() < 0.02, "bias {mean} σ");
    // The model σ at the centre: σ_R = Ra/2π / √(S/N) from the closed-form link budget.
    let sim_p = sim.params().clone();
    let r = 12.0;
    let rad = &sim_p.radiometry;
    let snr = rad
        .budget(rad.received_power_w(0.3, r), 0.0, sim.noise_bandwidth_hz())
        .snr();
    let expect =
        scanner_driver::amcw::sigma_range_m(scanner_driver::amcw::ambiguity_interval_m(10e6), snr);
    let c = f.index(128, 128);
    assert!(
        (f.range_sigma_m[c] as f64 / expect - 1.0).abs() < 1e-3,
        "{} vs {expect}",
        f.range_sigma_m[c]
    );
    let rms = (err.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let model = (sig.iter().map(|s| s * s).sum::<f64>() / n).sqrt();
    assert!(
        (rms / model - 1.0).abs() < 0.02,
        "rms {rms} vs model {model}"
    );
}

#[test]
fn range_is_nan_exactly_where_reflectance_gating_says() {
    // The satellite at 60 m with the threshold at the frame's median S/N: about half the returns gated.
    let text = format!(
        "duration_s: 100\nmodels_dir: {}\nobjects:\n  - name: t\n    model: box_satellite\n    translation: {{linear: {{position_m: [60, 0, 0.45]}}}}\n    attitude: {{rpy_rad: [0.3, 0.2, 2.7]}}\n",
        repo().join("config/models").display()
    );
    let sc = scene("gate", &[], &text);
    let mut p = params(128, 128);
    p.fov_azimuth_rad = 0.1;
    p.fov_elevation_rad = 0.1;
    let first = Simulator::new(p.clone(), sc.clone()).unwrap().generate(0.0);
    p.snr_threshold_db = first.stats.snr_median_db as f64 + 0.0123;
    let mut sim = Simulator::new(p.clone(), sc).unwrap();
    let f = sim.generate(0.0);
    let (mut gated, mut valid) = (0, 0);
    for k in 0..f.range_m.len() {
        let has_return = !f.true_range_m[k].is_nan();
        let snr_ok = f.snr_db[k] as f64 >= p.snr_threshold_db;
        let expect_valid = has_return && snr_ok && f.true_range_m[k] as f64 >= p.min_range_m;
        assert_eq!(
            !f.range_m[k].is_nan(),
            expect_valid,
            "pixel {k}: snr {} dB",
            f.snr_db[k]
        );
        assert_eq!(f.range_sigma_m[k].is_nan(), f.range_m[k].is_nan());
        if has_return && !snr_ok {
            gated += 1;
        }
        if expect_valid {
            valid += 1;
        }
        if !has_return {
            assert_eq!(f.reflectance[k], 0.0);
            assert_eq!(f.labels[k], 0);
        }
    }
    assert!(
        gated > 1000 && valid > 1000,
        "gated {gated} valid {valid}: the scene must exercise both"
    );
    assert_eq!(f.stats.gated_pixels, gated);
    assert_eq!(f.stats.valid_pixels, valid);
}

/// Möller–Trumbore in f64 over every triangle: the brute-force reference of the ray cast.
fn brute_force(
    mesh: &fts_models::TriangleMesh,
    o: Vector3<f64>,
    d: Vector3<f64>,
) -> Option<(f64, u16)> {
    let mut best: Option<(f64, u16)> = None;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.vertices[i as usize].coords);
        let (e1, e2) = (b - a, c - a);
        let p = d.cross(&e2);
        let det = e1.dot(&p);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = o - a;
        let u = s.dot(&p) / det;
        let q = s.cross(&e1);
        let v = d.dot(&q) / det;
        let tt = e2.dot(&q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && tt > 0.0 && best.is_none_or(|x| tt < x.0) {
            best = Some((tt, mesh.face_of_triangle[t]));
        }
    }
    best
}

#[test]
fn every_pixel_sees_the_target_where_it_was_at_that_pixels_time() {
    // fast_tumble: 6 deg/s. Reference: per-pixel pose, brute-force f64 ray cast.
    let sc = Scenario::load(repo().join("config/scenarios/fast_tumble.yaml")).unwrap();
    let model = sc.objects[0].model.clone();
    let mut p = params(96, 96);
    p.pose_sampling = "per_pixel".into();
    let mesh = model.triangulate(p.chord_error_m);
    let mut sim = Simulator::new(p, sc).unwrap();
    let t0 = 7.3;
    let f = sim.generate(t0);
    let base = sim.base_from_optical();
    let (mut checked, mut hits) = (0, 0);
    for i in (0..96).step_by(3) {
        for j in (0..96).step_by(3) {
            let t = f.stamp_s + f.raster.pixel_time_offset_s(i, j);
            let odom_from_optical = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                sim.odom_from_base(t).0,
            ) * base;
            let body_from_optical = sim.odom_from_object(0, t).inverse() * odom_from_optical;
            let o = body_from_optical.translation.vector;
            let d = body_from_optical.rotation * f.raster.direction(i, j);
            let k = f.index(i, j);
            let reference = brute_force(&mesh, o, d);
            checked += 1;
            match reference {
                Some((r, face)) => {
                    hits += 1;
                    assert!(
                        (f.true_range_m[k] as f64 - r).abs() < 2e-4,
                        "pixel ({i},{j}): {} vs {r}",
                        f.true_range_m[k]
                    );
                    assert_eq!(f.labels[k], face);
                }
                None => assert!(
                    f.true_range_m[k].is_nan(),
                    "pixel ({i},{j}) hit nothing in the reference"
                ),
            }
        }
    }
    assert!(hits > 50, "{hits} of {checked}");
}

#[test]
fn per_row_linear_pose_matches_per_pixel_pose() {
    let sc = Scenario::load(repo().join("config/scenarios/fast_tumble.yaml")).unwrap();
    let mut a = Simulator::new(params(128, 128), sc.clone()).unwrap();
    let mut pp = params(128, 128);
    pp.pose_sampling = "per_pixel".into();
    let mut b = Simulator::new(pp, sc).unwrap();
    let (fa, fb) = (a.generate(3.0), b.generate(3.0));
    let mut same = 0;
    let mut n = 0;
    for k in 0..fa.true_range_m.len() {
        if fa.labels[k] == fb.labels[k] {
            same += 1;
        }
        if !fa.true_range_m[k].is_nan()
            && !fb.true_range_m[k].is_nan()
            && fa.labels[k] == fb.labels[k]
        {
            n += 1;
            // Interpolation error bound: (ω Δt)² / 8 · R ≪ 1 µm; allow f32 resolution at 30 m.
            assert!(
                (fa.true_range_m[k] - fb.true_range_m[k]).abs() < 2e-5,
                "{k}"
            );
        }
    }
    assert!(n > 1000);
    assert!(
        same as f64 >= 0.999 * fa.labels.len() as f64,
        "labels differ at {} pixels",
        fa.labels.len() - same
    );
}

#[test]
fn row_attitude_corrected_points_land_on_the_true_surface_while_the_platform_rotates() {
    // Platform yawing at 0.3 rad/s and pitching at 0.2 rad/s: 10 Hz frames rotate 1.6 deg during a scan.
    let platform = "platform:\n  rate_rpy_rad_s: [0.0, 0.2, 0.3]\n";
    let sc = scene(
        "rot",
        &[("wall", &wall_model(0.5))],
        &wall_scenario(10.0, platform),
    );
    let mut p = params(128, 128);
    p.modulation.mode = "docking".into();
    let mut sim = Simulator::new(p, sc).unwrap();
    let f = sim.generate(1.0);
    let target_from_optical = f.truth.optical_from_target.inverse();
    let (mut worst, mut worst_raw, mut n) = (0.0f64, 0.0f64, 0);
    for i in 0..128 {
        for j in 0..128 {
            let k = f.index(i, j);
            let Some(p_opt) = f.point(i, j) else { continue };
            let sigma = f.range_sigma_m[k] as f64;
            // The wall's visible face is the body +x plane at 0.5 m.
            let q = target_from_optical * p_opt;
            let dist = (q.x - 0.5).abs();
            // Bound: 5 σ of noise plus the rotation within half a row (not corrected per row).
            let omega = (0.2f64.powi(2) + 0.3f64.powi(2)).sqrt();
            let intra_row = omega * 0.5 * f.raster.dwell_s * 128.0 * f.range_m[k] as f64;
            assert!(
                dist < 5.0 * sigma + intra_row + 1e-5,
                "pixel ({i},{j}) is {dist} m off the wall (σ {sigma})"
            );
            worst = worst.max(dist);
            // Without the per-row correction the point is far off.
            let raw =
                target_from_optical * Point3::from(f.raster.direction(i, j) * f.range_m[k] as f64);
            worst_raw = worst_raw.max((raw.x - 0.5).abs());
            n += 1;
        }
    }
    assert!(n > 10_000);
    assert!(
        worst_raw > 20.0 * worst,
        "correction matters: raw {worst_raw} vs corrected {worst}"
    );
}

#[test]
fn labels_retro_reflectors_and_determinism() {
    let sc = Scenario::load(repo().join("config/scenarios/cooperative_targets.yaml")).unwrap();
    let nfaces = sc.objects[0].model.faces.len() as u16;
    let mut a = Simulator::new(params(160, 160), sc.clone()).unwrap();
    let mut b = Simulator::new(params(160, 160), sc).unwrap();
    let fa = a.generate(2.0);
    let fb = b.generate(2.0);
    assert_eq!(
        fa.range_m.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        fb.range_m.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert!(fa.labels.iter().all(|&l| l <= nfaces));
    assert!(fa.labels.iter().any(|&l| l > 0));
    assert!(fa.stats.retro_pixels > 0, "retro-reflectors seen");
    let saturated = fa.reflectance.iter().filter(|&&r| r == 1.0).count();
    assert!(saturated >= fa.stats.retro_pixels as usize);
    assert!(
        fa.stats.snr_max_db > fa.stats.snr_median_db + 20.0,
        "retro returns are ~30 dB stronger"
    );
    // The next frame draws new noise.
    let fa2 = a.generate(2.0);
    let differ = fa
        .range_m
        .iter()
        .zip(&fa2.range_m)
        .filter(|(x, y)| !x.is_nan() && x != y)
        .count();
    assert!(differ > 100);
}

#[test]
fn second_object_labels_follow_the_targets() {
    let sc = Scenario::load(repo().join("config/scenarios/docking_approach.yaml")).unwrap();
    let n0 = sc.objects[0].model.faces.len() as u16;
    let n1 = sc.objects[1].model.faces.len() as u16;
    assert_eq!(sc.objects[1].label_offset, n0);
    // Put the scanner's view on the drifting CubeSat: at t = 60 s it is at y = 0, 1.5 m ahead.
    let mut p = params(128, 128);
    p.fov_azimuth_rad = 1.5;
    p.fov_elevation_rad = 1.5;
    let mut sim = Simulator::new(p, sc).unwrap();
    let f = sim.generate(60.0);
    assert!(
        f.labels.iter().any(|&l| l > n0 && l <= n0 + n1),
        "CubeSat visible"
    );
    assert!(
        f.labels.iter().any(|&l| l >= 1 && l <= n0),
        "target visible"
    );
}

#[test]
fn long_range_acquisition_switches_from_coarse_to_fine_modulation() {
    let sc = Scenario::load(repo().join("config/scenarios/long_range_acquisition.yaml")).unwrap();
    let mut sim = Simulator::new(params(256, 256), sc).unwrap();
    let f = sim.generate(0.0);
    assert_eq!(f.mode.name, "acquisition");
    assert!(f.stats.valid_pixels > 0, "the satellite is seen at 1 km");
    let r = f.stats.median_range_m;
    assert!(
        (r - 1000.0).abs() < 5.0,
        "median range {r} at 1 km (beyond the approach mode's 150 m beat interval)"
    );
    // At 130 m the acquisition band (120..1500 m) still holds (hysteresis); below 120 m it switches.
    let f = sim.generate(290.0);
    assert_eq!(f.mode.name, "acquisition");
    let _ = sim.generate(295.0);
    let f = sim.generate(295.1);
    assert_eq!(f.mode.name, "approach");
    assert!(
        (f.stats.median_range_m - 114.0).abs() < 3.0,
        "{}",
        f.stats.median_range_m
    );
}

#[test]
fn the_hemisphere_raster_sees_objects_all_around() {
    let sc = Scenario::load(repo().join("config/scenarios/hemisphere_sweep.yaml")).unwrap();
    let n = sc.objects.len();
    let mut p = params(256, 128);
    p.fov_azimuth_rad = std::f64::consts::PI;
    p.fov_elevation_rad = std::f64::consts::PI;
    let mut sim = Simulator::new(p, sc.clone()).unwrap();
    let f = sim.generate(0.0);
    for (k, o) in sc.objects.iter().enumerate() {
        let lo = o.label_offset;
        let hi = if k + 1 < n {
            sc.objects[k + 1].label_offset
        } else {
            u16::MAX
        };
        assert!(
            f.labels.iter().any(|&l| l > lo && l <= hi),
            "object {} not seen",
            o.name
        );
    }
}

#[test]
fn imu_attitude_drives_the_platform_through_the_backend_trait() {
    use scanner_driver::backend::{ScannerBackend, SimulatedScanner};
    let sc = scene(
        "imu",
        &[("wall", &wall_model(0.5))],
        &wall_scenario(10.0, ""),
    );
    let mut p = params(96, 96);
    p.attitude_source = "imu".into();
    p.modulation.mode = "docking".into();
    let mut b = SimulatedScanner::new(Simulator::new(p, sc).unwrap());
    assert!(
        !b.acquire(0.0).unwrap().stats.attitude_available,
        "no Imu yet"
    );
    // Yawing at 0.3 rad/s, sampled at 100 Hz.
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * t);
        b.platform_attitude(t, [q.i, q.j, q.k, q.w], [0.0, 0.0, 0.3])
            .unwrap();
    }
    assert!(
        b.platform_attitude(1.0, [0.0, 0.0, 0.0, 0.0], [0.0; 3])
            .is_err(),
        "bad samples are refused"
    );
    let f = b.acquire(1.0).unwrap();
    assert!(f.stats.attitude_available);
    assert!((f.odom_from_base_link.euler_angles().2 - 0.3 * f.stamp_s).abs() < 1e-9);
    // The first row was measured half a scan before the stamp: its reference rotation is the yaw
    // over that interval.
    let dt = f.raster.pixel_time_offset_s(0, 48);
    assert!((f.row_reference_from_scanner[0].angle() - 0.3 * dt.abs()).abs() < 1e-9);
    let target_from_optical = f.truth.optical_from_target.inverse();
    let mut n = 0;
    for i in 0..96 {
        for j in 0..96 {
            if let Some(pt) = f.point(i, j) {
                let q = target_from_optical * pt;
                let k = f.index(i, j);
                let intra_row = 0.3 * 0.5 * f.raster.dwell_s * 96.0 * f.range_m[k] as f64;
                let lever = 0.3 * 0.75 * f.raster.pixel_time_offset_s(i, j).abs();
                assert!(
                    (q.x - 0.5).abs() < 5.0 * f.range_sigma_m[k] as f64 + intra_row + lever + 1e-5,
                    "({i},{j}) off by {} σ {} label {}",
                    q.x - 0.5,
                    f.range_sigma_m[k],
                    f.labels[k]
                );
                n += 1;
            }
        }
    }
    assert!(n > 5000);
}

#[test]
fn imu_stop_holds_the_platform_attitude_and_marks_frames_stale() {
    use scanner_driver::backend::{ScannerBackend, SimulatedScanner};
    use scanner_driver::motion::AttitudePush;
    let sc = scene(
        "imu_stale",
        &[("wall", &wall_model(0.5))],
        &wall_scenario(10.0, ""),
    );
    let mut p = params(32, 32);
    p.attitude_source = "imu".into();
    p.imu_timeout_s = 0.5;
    p.imu_clock_jump_s = 2.0;
    let mut b = SimulatedScanner::new(Simulator::new(p, sc).unwrap());
    // Yawing at 0.3 rad/s at 100 Hz for 1 s, then the IMU stops.
    for k in 0..=100 {
        let t = k as f64 * 0.01;
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * t);
        assert_eq!(
            b.platform_attitude(t, [q.i, q.j, q.k, q.w], [0.0, 0.0, 0.3])
                .unwrap(),
            AttitudePush::Appended
        );
    }
    // Frame 0 (scan 0..0.09 s) is covered by the samples.
    let f = b.acquire(0.0).unwrap();
    assert!(f.stats.attitude_available && !f.stats.attitude_stale);
    assert_eq!(f.stats.attitude_gap_s, 0.0);
    // Frames long after the IMU stopped: the yaw stays at the value reached at the limit.
    let held = 0.3 * 1.5;
    for t_start in [2.0, 5.0, 60.0] {
        let f = b.acquire(t_start).unwrap();
        let yaw = f.odom_from_base_link.euler_angles().2;
        assert!((yaw - held).abs() < 1e-9, "t {t_start}: yaw {yaw}");
        assert!(f.stats.attitude_stale, "t {t_start}");
        assert!(
            f.stats.attitude_gap_s > t_start - 1.0,
            "{}",
            f.stats.attitude_gap_s
        );
        assert!(
            f.row_reference_from_scanner
                .iter()
                .all(|r| r.angle() < 1e-12),
            "no motion within a held frame"
        );
    }
    // A jump back of the IMU clock restarts the track; the next frame is fresh again.
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, -0.2);
    assert!(
        b.platform_attitude(0.5, [q.i, q.j, q.k, q.w], [0.0; 3])
            .is_err(),
        "0.5 s older than the newest: refused as out of order"
    );
    let r = b.platform_attitude(-5.0, [q.i, q.j, q.k, q.w], [0.0; 3]);
    assert!(
        matches!(r, Ok(AttitudePush::Restarted { dropped: 101, .. })),
        "{r:?}"
    );
    for k in 1..=100 {
        let t = -5.0 + k as f64 * 0.01;
        b.platform_attitude(t, [q.i, q.j, q.k, q.w], [0.0; 3])
            .unwrap();
    }
    let f = b.acquire(-4.5).unwrap();
    assert!(!f.stats.attitude_stale);
    assert!((f.odom_from_base_link.euler_angles().2 + 0.2).abs() < 1e-9);
}
