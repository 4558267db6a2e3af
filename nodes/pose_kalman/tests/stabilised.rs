//! Platform-stabilised filtering and adaptive measurement noise.
//!
//! * A target whose motion in the inertial `odom` frame is drawn from the filter's own process model,
//!   seen from a scanner on a rolling, pitching and yawing platform (the docking scenario's 3–4 mrad at
//!   0.03–0.07 Hz, scanner on its 0.75 m lever arm) at 100 m: with `odom_from_reference` on every
//!   measurement the filter is consistent in the optical frame (NEES of all 12 error components, outputs
//!   through `estimate_in_reference`, in the χ² band), without it the platform's rotation is taken as
//!   target motion and the filter is biased and gates measurements.
//! * A measurement stream whose covariance is 25 times too small (σ 5×, the end-to-end matcher's
//!   overconfidence): without adaptation the gate rejects most of it; with it the learnt scale comes out
//!   near 25 and the filter is consistent again, while an honest stream leaves the scale at 1 and
//!   sporadic outliers are still gated.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Noise, Truth, error12, gauss3, propagate_truth};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use pose_kalman::{Params, PlatformMotion, PlatformTrack, PoseFilter, Rejection, so3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const DT: f64 = 0.1;

/// `odom_from_optical` of the docking scenario's platform at `t`, with its angular velocity (odom axes)
/// and the velocity of the scanner origin, by central differences of the closed form.
fn platform(t: f64) -> Isometry3<f64> {
    let s = |a: f64, f: f64, ph: f64| a * (std::f64::consts::TAU * f * t + ph).sin();
    let base = UnitQuaternion::from_euler_angles(
        s(0.003, 0.05, 0.0),
        s(0.004, 0.07, 1.0),
        s(0.003, 0.03, 2.0),
    );
    Isometry3::from_parts(Translation3::identity(), base)
        * Isometry3::from_parts(
            Translation3::new(0.6, 0.0, 0.45),
            UnitQuaternion::from_euler_angles(
                -std::f64::consts::FRAC_PI_2,
                0.0,
                -std::f64::consts::FRAC_PI_2,
            ),
        )
}

fn platform_motion(t: f64) -> PlatformMotion {
    let h = 1e-5;
    let (a, b) = (platform(t - h), platform(t + h));
    PlatformMotion {
        odom_from_reference: platform(t),
        angular_velocity_radps: so3::log(&(b.rotation * a.rotation.inverse())) / (2.0 * h),
        linear_velocity_mps: (b.translation.vector - a.translation.vector) / (2.0 * h),
    }
}

/// The inertial truth seen in the optical frame at `t` (velocity and attitude relative to the rotating,
/// translating optical frame; body rate w.r.t. inertial space is frame-independent).
fn in_optical(x: &Truth, t: f64) -> Truth {
    let m = platform_motion(t);
    let rt = m.odom_from_reference.rotation.inverse();
    let p = rt * (x.p - m.odom_from_reference.translation.vector);
    let w_ref = rt * m.angular_velocity_radps;
    Truth {
        p,
        v: rt * (x.v - m.linear_velocity_mps) - w_ref.cross(&p),
        q: rt * x.q,
        w: x.w,
    }
}

struct RunStats {
    /// Sum over steps (after the first second) of the 12-dof NEES, and the count.
    nees12: f64,
    /// Sum of the 6-dof pose NEES.
    nees6: f64,
    n: usize,
    gated: u64,
    /// Sum of squared bearing (lateral position / range) errors [rad²].
    bearing_err2: f64,
}

/// One 30 s run at 100 m, 10 Hz, matcher noise; `compensate` attaches `odom_from_reference` (from a
/// [`PlatformTrack`] fed at the frame stamps, as the node does from TF) and outputs go through
/// `estimate_in_reference`.
fn run(seed: u64, compensate: bool) -> RunStats {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // A quiet target (process noise 0.002 m/s²/√Hz, a tenth of the default): the platform's motion,
    // not the target's, is what the unstabilised filter must mistake for target motion.
    let params = Params {
        linear_accel_noise_mps2_per_sqrt_hz: 0.002,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: 0.002,
        initial_angular_accel_noise_radps2_per_sqrt_hz: 1.0e-4,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    let noise = Noise::matcher();
    let mut track = PlatformTrack::new(2.0, 0.3);
    // Inertial truth at ~100 m ahead of the scanner (odom x forward), drifting and tumbling.
    let mut x = Truth {
        p: Vector3::new(100.0, 1.5, -0.8),
        v: Vector3::new(-0.5, 0.01, 0.02),
        q: UnitQuaternion::from_euler_angles(0.3, -0.2, 2.8),
        w: Vector3::new(0.004, 0.008, 0.012),
    };
    let mut st = RunStats {
        nees12: 0.0,
        nees6: 0.0,
        n: 0,
        gated: 0,
        bearing_err2: 0.0,
    };
    for k in 0..300 {
        let t = k as f64 * DT;
        if k > 0 {
            propagate_truth(
                &mut rng,
                &mut x,
                DT,
                params.linear_accel_noise_mps2_per_sqrt_hz,
                params.angular_accel_noise_radps2_per_sqrt_hz,
                10,
            );
        }
        track.push(t, platform(t)).unwrap();
        let opt = in_optical(&x, t);
        let mut m = noise.measure(&mut rng, t, &opt.p, &opt.q);
        let motion = track.motion_at(t).unwrap();
        if compensate {
            // The measurement noise is isotropic, so its covariance is the same in odom axes.
            m.odom_from_reference = Some(motion.odom_from_reference);
        }
        if let Err(Rejection::Gated { .. }) = f.process(&m) {
            st.gated += 1;
        }
        let e = f.estimate_in_reference(t, Some(&motion)).unwrap();
        if t < 1.0 {
            continue;
        }
        let err = error12(&e, &opt);
        if compensate {
            // (Unstabilised, the rate state means the rate relative to the optical frame: only the pose
            // NEES compares like with like.)
            st.nees12 += err.dot(&e.covariance.cholesky().unwrap().solve(&err));
        }
        let idx = [0usize, 1, 2, 6, 7, 8];
        let mut e6 = nalgebra::Vector6::zeros();
        let mut c6 = nalgebra::Matrix6::zeros();
        for (i, a) in idx.iter().enumerate() {
            e6[i] = err[*a];
            for (j, b) in idx.iter().enumerate() {
                c6[(i, j)] = e.covariance[(*a, *b)];
            }
        }
        st.nees6 += e6.dot(&c6.cholesky().unwrap().solve(&e6));
        let lateral = Vector3::new(err[0], err[1], 0.0);
        st.bearing_err2 += (lateral.norm() / opt.p.norm()).powi(2);
        st.n += 1;
    }
    st
}

/// The law: with compensation the filter on a rotating platform is as consistent as on a fixed one —
/// the grand mean of the 12-dof NEES over 20 runs × 290 steps is within ±12% of 12 (the standard error of
/// that correlated mean is ≈ 0.3, so this is ≈ 5σ) and the 6-dof pose NEES within ±12% of 6, and fewer than
/// 0.5% of measurements are gated (the gate's p = 0.001). Without it the pose NEES is several times its
/// expectation and the gate rejects measurements: the test fails without the stabilised frame.
#[test]
fn stabilised_frame_is_consistent_on_a_rotating_platform_and_the_unstabilised_one_is_not() {
    let runs = 20;
    let (mut a12, mut a6, mut an, mut ag, mut ab) = (0.0, 0.0, 0usize, 0u64, 0.0);
    // (The noise model is isotropic, so the covariance needs no rotation between the frames.)
    let (mut b6, mut bn, mut bg, mut bb) = (0.0, 0usize, 0u64, 0.0);
    for r in 0..runs {
        let s = run(100 + r, true);
        a12 += s.nees12;
        a6 += s.nees6;
        an += s.n;
        ag += s.gated;
        ab += s.bearing_err2;
        let u = run(100 + r, false);
        b6 += u.nees6;
        bn += u.n;
        bg += u.gated;
        bb += u.bearing_err2;
    }
    let (m12, m6, mu6) = (a12 / an as f64, a6 / an as f64, b6 / bn as f64);
    let (rms_s, rms_u) = ((ab / an as f64).sqrt(), (bb / bn as f64).sqrt());
    println!(
        "stabilised: NEES12 {m12:.2}, NEES6 {m6:.2}, gated {ag}, bearing RMS {:.4} deg; \
         unstabilised: NEES6 {mu6:.2}, gated {bg}, bearing RMS {:.4} deg",
        rms_s.to_degrees(),
        rms_u.to_degrees()
    );
    assert!((m12 - 12.0).abs() < 0.12 * 12.0, "stabilised NEES12 {m12}");
    assert!((m6 - 6.0).abs() < 0.12 * 6.0, "stabilised NEES6 {m6}");
    assert!(
        (ag as f64) < 0.005 * (runs as f64 * 300.0),
        "stabilised gated {ag}"
    );
    assert!(
        mu6 > 3.0 * 6.0,
        "unstabilised NEES6 {mu6} should be far off"
    );
    assert!(bg > 10 * ag.max(1), "unstabilised gated {bg} vs {ag}");
    assert!(rms_u > 2.0 * rms_s, "bearing RMS {rms_u} vs {rms_s}");
}

/// Measurements expressed in odom by the filter and outputs brought back: a noise-free static target on a
/// rotating platform is reproduced exactly (round trip of the frame change, incl. the lever arm).
#[test]
fn round_trip_of_the_frame_change_is_exact_for_a_fixed_target() {
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    let p_odom = Vector3::new(30.0, -2.0, 1.0);
    let q_odom = UnitQuaternion::from_euler_angles(1.0, 0.5, -2.0);
    let mut cov = [0.0; 36];
    for i in 0..6 {
        cov[7 * i] = if i < 3 { 1e-6 } else { 1e-8 };
    }
    for k in 0..100 {
        let t = k as f64 * DT;
        let x = Truth {
            p: p_odom,
            v: Vector3::zeros(),
            q: q_odom,
            w: Vector3::zeros(),
        };
        let opt = in_optical(&x, t);
        let m = pose_kalman::PoseMeasurement {
            stamp_s: t,
            pose: pose_kalman::Pose::new(opt.p, opt.q),
            covariance: cov,
            equivalent_poses: vec![],
            odom_from_reference: Some(platform(t)),
        };
        f.process(&m).unwrap();
        assert!(f.is_stabilised());
        let e = f
            .estimate_in_reference(t, Some(&platform_motion(t)))
            .unwrap();
        assert!((e.state.position_m - opt.p).norm() < 1e-6);
        assert!(e.state.attitude.angle_to(&opt.q) < 1e-8);
        if t > 2.0 {
            // Velocity and attitude rate seen in the optical frame are the platform's motion, which the
            // outputs reproduce (the filter's own inertial velocity is ~0).
            assert!((e.state.velocity_mps - opt.v).norm() < 2e-4, "{t}");
            let rel = e.relative_rate_radps();
            let true_rel = -(opt.q.inverse()
                * (platform(t).rotation.inverse() * platform_motion(t).angular_velocity_radps));
            assert!((rel - true_rel).norm() < 1e-5, "{rel} vs {true_rel}");
        }
    }
    // Without the platform motion a stabilised track has no reference-frame estimate.
    assert!(f.estimate_in_reference(9.9, None).is_none());
    // A measurement without odom_from_reference re-initialises (frames are never mixed), counted.
    let m = pose_kalman::PoseMeasurement {
        stamp_s: 10.0,
        pose: pose_kalman::Pose::new(p_odom, q_odom),
        covariance: cov,
        equivalent_poses: vec![],
        odom_from_reference: None,
    };
    assert!(matches!(
        f.process(&m),
        Ok(pose_kalman::Accepted::Initialised {
            reinitialised: true
        })
    ));
    assert_eq!(f.counters().frame_changes, 1);
    assert!(!f.is_stabilised());
}

/// One 40 s run of matcher-like measurements at 30 m whose true noise is `true_factor` × the reported
/// covariance (variance), plus an outlier (3 m off: 15σ of the true noise at 30 m) every 50th frame. Returns (final noise scale, gated
/// fraction after 10 s excluding the outliers, outliers accepted, mean 12-dof NEES after 10 s).
fn overconfident_run(seed: u64, true_factor: f64, adaptive: bool) -> (f64, f64, u64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // The truth below is driven by isotropic linear noise and the nominal angular noise: so is the filter.
    let params = Params {
        adaptive_measurement_noise: adaptive,
        lateral_accel_noise_mps2_per_sqrt_hz: Params::default().linear_accel_noise_mps2_per_sqrt_hz,
        initial_angular_accel_noise_radps2_per_sqrt_hz: Params::default()
            .angular_accel_noise_radps2_per_sqrt_hz,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    let reported = Noise::matcher();
    let truth_noise = Noise {
        pos_base_m: reported.pos_base_m * true_factor.sqrt(),
        pos_frac: reported.pos_frac * true_factor.sqrt(),
        rot_sigma_rad: reported.rot_sigma_rad * true_factor.sqrt(),
    };
    let mut x = Truth {
        p: Vector3::new(0.5, -0.3, 30.0),
        v: Vector3::new(0.0, 0.01, -0.1),
        q: UnitQuaternion::from_euler_angles(0.2, 1.0, -0.5),
        w: Vector3::new(0.01, 0.02, -0.01),
    };
    let (mut gated, mut counted, mut outliers_in, mut nees, mut n) = (0u64, 0u64, 0u64, 0.0, 0);
    for k in 0..400 {
        let t = k as f64 * DT;
        if k > 0 {
            propagate_truth(
                &mut rng,
                &mut x,
                DT,
                params.linear_accel_noise_mps2_per_sqrt_hz,
                params.angular_accel_noise_radps2_per_sqrt_hz,
                10,
            );
        }
        let mut m = truth_noise.measure(&mut rng, t, &x.p, &x.q);
        m.covariance = reported.covariance(&x.p);
        let outlier = k % 50 == 49;
        if outlier {
            m.pose.position_m += gauss3(&mut rng).normalize() * 3.0;
        }
        let r = f.process(&m);
        if t >= 10.0 {
            if outlier {
                if r.is_ok() {
                    outliers_in += 1;
                }
            } else {
                counted += 1;
                if matches!(r, Err(Rejection::Gated { .. })) {
                    gated += 1;
                }
                let e = f.estimate(t).unwrap();
                let err = error12(&e, &x);
                nees += err.dot(&e.covariance.cholesky().unwrap().solve(&err));
                n += 1;
            }
        }
    }
    (
        f.noise_scale(),
        gated as f64 / counted as f64,
        outliers_in,
        nees / n as f64,
    )
}

/// The law: E[NIS] = 6 only with the true measurement covariance. With a stream 25× overconfident the
/// fixed filter gates most of it (NIS ≈ 25 χ²₆ ≫ 22.5); the adaptive one learns a scale within the
/// deadband of 25 ([25/1.5, 25·1.5]), gates < 2% of the good measurements after 10 s, keeps rejecting
/// 3 m outliers (d² ≈ (3 m)² / (25 · (0.04 m)²) ≈ 225 at 30 m), and its NEES is within a factor 2 of 12.
/// An honest stream keeps the scale at 1 (a deadband step has p ≈ 1% per window).
#[test]
fn adaptive_noise_learns_a_consistent_overconfidence_and_leaves_honest_streams_alone() {
    let mut fixed_gated = 0.0;
    for seed in 0..5 {
        let (scale, gated, outliers_in, nees) = overconfident_run(seed, 25.0, true);
        println!(
            "adaptive: scale {scale:.1}, gated {gated:.3}, outliers in {outliers_in}, NEES {nees:.1}"
        );
        assert!(
            (25.0 / 1.5 - 1.0..=25.0 * 1.5).contains(&scale),
            "scale {scale}"
        );
        assert!(gated < 0.02, "gated fraction {gated}");
        assert_eq!(outliers_in, 0, "outliers must stay gated");
        assert!((6.0..=24.0).contains(&nees), "NEES {nees}");
        let (s1, g1, _, _) = overconfident_run(seed, 25.0, false);
        assert_eq!(s1, 1.0);
        fixed_gated += g1 / 5.0;
        let (honest, g_h, o_h, nees_h) = overconfident_run(seed + 50, 1.0, true);
        println!("honest: scale {honest:.2}, gated {g_h:.3}, NEES {nees_h:.1}");
        assert!(honest <= 1.6, "honest scale {honest}");
        assert_eq!(o_h, 0);
    }
    println!("fixed filter on the overconfident stream: gated fraction {fixed_gated:.3}");
    assert!(fixed_gated > 0.5, "fixed gated {fixed_gated}");
}

/// A tentative track initialised from overconfident measurements restarts once the adaptive scale
/// learns the overconfidence: a target tumbling at 6 °/s (the fast-tumble scenario) measured with a
/// covariance 50× too small gets a rate from its first two measurements that is wrong by far more than
/// the filter believes, and every later measurement is gated. When the first adaptation window (20
/// measurements, gated ones included) raises the scale, the track restarts with the learnt scale and is
/// tracking within a second — instead of coasting on the wrong rate until `reinit_timeout_s` (5 s).
#[test]
fn unconfirmed_track_restarts_when_the_noise_scale_is_learnt() {
    // Re-acquisition (five consecutive gated measurements) would restart the track first; this checks the
    // adaptive-scale restart on its own.
    let params = Params {
        reacquire_after_gated: 0,
        linear_accel_noise_mps2_per_sqrt_hz: 0.002,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: 0.002,
        initial_angular_accel_noise_radps2_per_sqrt_hz: 1.0e-4,
        // The 6 s run checks the restart, not the start-up window (tests/startup.rs): the former 1 s
        // consistent run, so the restarted track is tracking by the end.
        converged_consistent_measurements: 10,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let reported = Noise {
        pos_base_m: 0.0005,
        pos_frac: 0.0,
        rot_sigma_rad: 0.0001,
    };
    let factor: f64 = 50.0;
    let truth_noise = Noise {
        pos_base_m: reported.pos_base_m * factor.sqrt(),
        pos_frac: 0.0,
        rot_sigma_rad: reported.rot_sigma_rad * factor.sqrt(),
    };
    let mut x = Truth {
        p: Vector3::new(0.3, 0.2, 30.0),
        v: Vector3::zeros(),
        q: UnitQuaternion::from_euler_angles(0.2, -0.3, 2.9),
        w: Vector3::new(0.0314, 0.0524, 0.0838),
    };
    let mut tracking_from = None;
    for k in 0..60 {
        let t = k as f64 * DT;
        if k > 0 {
            propagate_truth(&mut rng, &mut x, DT, 0.0, 0.0, 10);
        }
        let mut m = truth_noise.measure(&mut rng, t, &x.p, &x.q);
        m.covariance = reported.covariance(&x.p);
        let _ = f.process(&m);
        let e = f.estimate(t).unwrap();
        if e.status == pose_kalman::Status::Tracking && tracking_from.is_none() {
            tracking_from = Some(t);
        }
    }
    let c = f.counters();
    println!(
        "{c:?}, tracking from {tracking_from:?}, scale {}",
        f.noise_scale()
    );
    assert!(c.unconfirmed_reinitialisations >= 1, "{c:?}");
    assert_eq!(c.reinitialisations, c.unconfirmed_reinitialisations);
    assert!(f.noise_scale() > 50.0 / 1.5 - 1.0, "{}", f.noise_scale());
    let e = f.estimate(5.9).unwrap();
    assert_eq!(e.status, pose_kalman::Status::Tracking);
    let err = error12(&e, &x);
    assert!(
        err.fixed_rows::<3>(9).norm() < 0.002,
        "rate error {} rad/s",
        err.fixed_rows::<3>(9).norm()
    );
}

/// Re-acquisition (the fast-tumble start-up coast, fts_eval 6 deg/s at 30 m: frames 2–13 there carried a
/// 15–30 mm bias, the still-free velocity of the two-measurement track took the first jump as 0.22 m/s,
/// and every later measurement was gated until `reinit_timeout_s`). Here the first five measurements are
/// off by 0.3 m (a track started on biased measurements) and the rest are right: without re-acquisition
/// the track coasts, gating everything, for seconds; with it, the fifth consecutive gated
/// measurement starts a fresh track from the five, which takes over at once and converges.
#[test]
fn reacquires_after_consistent_gated_run() {
    let mut results = Vec::new();
    for reacquire in [0u32, 5] {
        let params = Params {
            reacquire_after_gated: reacquire,
            ..Params::default()
        };
        let mut f = PoseFilter::new(&params).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let noise = Noise {
            pos_base_m: 0.002,
            pos_frac: 0.0,
            rot_sigma_rad: 0.03f64.to_radians(),
        };
        let mut x = Truth {
            p: Vector3::new(0.0, 0.0, 30.0),
            v: Vector3::zeros(),
            q: UnitQuaternion::from_euler_angles(0.2, -0.3, 2.9),
            w: Vector3::new(0.0314, 0.0524, 0.0838),
        };
        let mut first_accepted_after = None;
        let mut max_err_late: f64 = 0.0;
        for k in 0..60 {
            let t = k as f64 * DT;
            if k > 0 {
                propagate_truth(&mut rng, &mut x, DT, 0.0, 0.0, 10);
            }
            let mut m = noise.measure(&mut rng, t, &x.p, &x.q);
            if k < 5 {
                m.pose.position_m.x -= 0.3;
            }
            let r = f.process(&m);
            if k >= 5 && r.is_ok() && first_accepted_after.is_none() {
                first_accepted_after = Some(t);
            }
            if k >= 30 && f.estimate(t).unwrap().status != pose_kalman::Status::Lost {
                let e = f.estimate(t).unwrap();
                max_err_late = max_err_late.max((e.state.position_m - x.p).norm());
            }
        }
        results.push((first_accepted_after, max_err_late, *f.counters()));
    }
    println!("{results:?}");
    let (off, on) = (&results[0], &results[1]);
    assert_eq!(off.2.reacquisitions, 0);
    assert_eq!(on.2.reacquisitions, 1, "{:?}", on.2);
    // Off: everything gated for seconds (until the adaptive noise scale, learning from the gated
    // distances, has inflated the measurement covariance enough), and the track is still off then.
    assert!(off.0.is_none_or(|t| t > 3.0), "{off:?}");
    assert!(off.1 > 0.05, "{off:?}");
    // On: the fifth consecutive gated measurement (t = 0.9 s) re-acquires; accurate afterwards.
    assert!(on.0.is_some_and(|t| t < 0.95), "{on:?}");
    assert!(on.1 < 0.01, "{on:?}");
}
