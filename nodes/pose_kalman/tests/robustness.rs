//! Dropout, outliers, symmetry-equivalent poses, input checks, late measurements and re-initialisation.
#![allow(clippy::unwrap_used)]

mod common;

/// Process noise of the simulated truth (a quiet target; the filter default is 0.02 m/s²/√Hz).
const LIN_ASD: f64 = 0.002;
const ANG_ASD: f64 = 1e-4;

use common::{Noise, Truth, error12, propagate_truth};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use pose_kalman::{Accepted, Params, Pose, PoseFilter, PoseMeasurement, Rejection, Status, so3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn truth0() -> Truth {
    Truth {
        p: Vector3::new(1.0, -0.5, 20.0),
        v: Vector3::new(0.02, 0.01, -0.1),
        q: UnitQuaternion::from_euler_angles(2.0, -0.7, 3.0),
        w: Vector3::new(0.02, -0.03, 0.05),
    }
}

fn position_sigma(e: &pose_kalman::Estimate) -> f64 {
    (e.covariance[(0, 0)] + e.covariance[(1, 1)] + e.covariance[(2, 2)]).sqrt()
}

/// 10 Hz measurements, none from 5 s to 7 s: the estimate coasts (status coasting), its covariance grows
/// monotonically during the gap and the error stays within 3σ; after measurements return it reconverges to
/// the pre-gap accuracy.
#[test]
fn dropout_coasts_with_growing_covariance_then_reconverges() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // Isotropic linear noise and one angular noise (the simulated truth's are isotropic).
    let params = Params {
        lateral_accel_noise_mps2_per_sqrt_hz: Params::default().linear_accel_noise_mps2_per_sqrt_hz,
        initial_angular_accel_noise_radps2_per_sqrt_hz: Params::default()
            .angular_accel_noise_radps2_per_sqrt_hz,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    let noise = Noise::matcher();
    let mut x = truth0();
    let mut sigma_before = 0.0;
    let mut last_sigma = 0.0;
    for k in 0..150 {
        let t = k as f64 * 0.1;
        if k > 0 {
            propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 10);
        }
        let in_gap = (5.0..7.0).contains(&t);
        if !in_gap {
            f.process(&noise.measure(&mut rng, t, &x.p, &x.q)).unwrap();
        }
        let e = f.estimate(t).unwrap();
        let err = error12(&e, &x);
        let s = position_sigma(&e);
        if (4.9..5.0).contains(&t) {
            sigma_before = s;
        }
        if in_gap {
            assert!(
                s > last_sigma,
                "covariance must grow while coasting: {s} after {last_sigma}"
            );
            if t > 5.55 {
                assert_eq!(e.status, Status::Coasting);
            }
            assert!(
                err.fixed_rows::<3>(0).norm() < 3.0 * s,
                "coasting error {} vs 3σ {}",
                err.norm(),
                3.0 * s
            );
        }
        if t >= 8.0 {
            assert_eq!(e.status, Status::Tracking);
            assert!(
                s < 1.5 * sigma_before,
                "σ {s} not back to pre-gap {sigma_before}"
            );
            assert!(err.fixed_rows::<3>(0).norm() < 3.0 * s);
        }
        last_sigma = s;
    }
    assert_eq!(f.counters().rejected_outlier, 0);
    // Growth over the gap is more than the measurement-limited level: the filter knew it was coasting.
    let mid = f.estimate(15.0).unwrap();
    assert!(position_sigma(&mid) < sigma_before * 1.5);
}

/// 5% of the measurements replaced by gross errors (0.3–2 m or 5–60°): every one is rejected and counted,
/// and the estimate is as good as without them.
#[test]
fn outliers_are_rejected_and_counted() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    // The filter's process noise is that of the simulated truth.
    let mut f = PoseFilter::new(&Params {
        linear_accel_noise_mps2_per_sqrt_hz: LIN_ASD,
        // Isotropic, one angular noise throughout: the noise of the simulated truth.
        lateral_accel_noise_mps2_per_sqrt_hz: LIN_ASD,
        initial_angular_accel_noise_radps2_per_sqrt_hz: 1.0e-4,
        ..Params::default()
    })
    .unwrap();
    let noise = Noise::matcher();
    let mut x = truth0();
    let mut injected = 0;
    let mut max_err: f64 = 0.0;
    for k in 0..400 {
        let t = k as f64 * 0.1;
        if k > 0 {
            propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 10);
        }
        let mut m = noise.measure(&mut rng, t, &x.p, &x.q);
        if k > 10 && rng.random_range(0..20) == 0 {
            injected += 1;
            if rng.random_bool(0.5) {
                let dir = common::gauss3(&mut rng).normalize();
                m.pose.position_m += dir * rng.random_range(0.3..2.0);
            } else {
                let axis = common::gauss3(&mut rng).normalize();
                let angle = rng.random_range(5.0f64..60.0).to_radians();
                m.pose.orientation = (so3::exp(&(axis * angle)) * x.q).into_inner();
            }
            assert!(matches!(f.process(&m), Err(Rejection::Gated { .. })));
        } else {
            let _ = f.process(&m);
        }
        if k > 20 {
            let e = f.estimate(t).unwrap();
            max_err = max_err.max(error12(&e, &x).fixed_rows::<3>(0).norm());
        }
    }
    let c = f.counters();
    assert!(injected > 10);
    // Every injected outlier and at most a couple of genuine measurements (the gate is at p = 0.999).
    assert!(
        c.rejected_outlier >= injected && c.rejected_outlier <= injected + 3,
        "{c:?} injected {injected}"
    );
    assert!(max_err < 0.03, "position error {max_err} m");
}

/// A target with a 2-fold symmetry about its body z axis: the matcher reports either of the two
/// equivalent poses first, at random. With the equivalents supplied the filter picks the one nearest its
/// prediction every time and never flips; without them, the flipped ones are gated as outliers.
#[test]
fn symmetric_model_never_flips() {
    let sym = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Noise::matcher();
    for with_equivalents in [true, false] {
        // Without the equivalents, five flipped poses in a row (p = 1/32 per window here) agree among
        // themselves and would re-acquire the track on the flipped attitude, which is what
        // re-acquisition is for (see reacquires_after_consistent_gated_run); this case checks the gate.
        let params = Params {
            reacquire_after_gated: if with_equivalents { 5 } else { 0 },
            ..Params::default()
        };
        let mut f = PoseFilter::new(&params).unwrap();
        let mut x = truth0();
        let mut flipped = 0;
        for k in 0..200 {
            let t = k as f64 * 0.1;
            if k > 0 {
                propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 10);
            }
            let mut m = noise.measure(&mut rng, t, &x.p, &x.q);
            let q = UnitQuaternion::new_normalize(m.pose.orientation);
            let other = Pose::new(m.pose.position_m, q * sym);
            // The first one initialises with the truth-side pose; later the primary is random.
            if k > 0 && rng.random_bool(0.5) {
                flipped += 1;
                m.pose = other;
                if with_equivalents {
                    m.equivalent_poses = vec![other, Pose::new(m.pose.position_m, q)];
                }
            } else if with_equivalents {
                m.equivalent_poses = vec![m.pose, other];
            }
            let _ = f.process(&m);
            let e = f.estimate(t).unwrap();
            let att_err = so3::log(&(x.q * e.state.attitude.inverse())).norm();
            // A flip would be a 180 deg error; early on the rate is still unknown (sigma 0.1 rad/s).
            let bound = if k > 30 { 0.5f64 } else { 5.0 }.to_radians();
            assert!(
                att_err < bound,
                "attitude error {} deg at k={k} with_equivalents={with_equivalents} {:?}",
                att_err.to_degrees(),
                f.counters()
            );
        }
        let c = f.counters();
        if with_equivalents {
            // The p = 0.999 gate may reject a genuine one or two of the 200.
            assert!(c.rejected_outlier <= 2, "{c:?}");
            assert!(
                c.equivalent_pose_used + c.rejected_outlier >= flipped
                    && c.equivalent_pose_used <= flipped
            );
        } else {
            assert!(
                c.rejected_outlier >= flipped && c.rejected_outlier <= flipped + 2,
                "{c:?}"
            );
            assert_eq!(c.equivalent_pose_used, 0);
        }
    }
}

fn good(t: f64) -> PoseMeasurement {
    Noise::matcher().measure(
        &mut ChaCha8Rng::seed_from_u64(t.to_bits()),
        t,
        &Vector3::new(0.0, 0.0, 10.0),
        &UnitQuaternion::identity(),
    )
}

#[test]
fn invalid_inputs_are_rejected_or_floored_and_counted() {
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    let mut m = good(0.0);
    m.covariance[7] = f64::NAN;
    let e = f.process(&m).unwrap_err();
    assert!(e.to_string().contains("covariance[7]"), "{e}");
    let mut m = good(0.0);
    m.pose.position_m.x = f64::INFINITY;
    assert!(matches!(f.process(&m), Err(Rejection::Invalid(_))));
    let mut m = good(0.0);
    m.pose.orientation = Quaternion::new(0.0, 0.0, 0.0, 0.0);
    let e = f.process(&m).unwrap_err();
    assert!(e.to_string().contains("norm"), "{e}");
    let mut m = good(0.0);
    m.stamp_s = f64::NAN;
    assert!(f.process(&m).is_err());
    assert_eq!(f.counters().rejected_invalid, 4);
    assert!(!f.is_initialised());

    // Zero and negative variances floored (6 of them), quaternion renormalised; the filter still works.
    let mut m = good(0.0);
    m.covariance = [0.0; 36];
    m.covariance[7] = -1.0;
    m.pose.orientation *= 2.0;
    assert_eq!(
        f.process(&m).unwrap(),
        Accepted::Initialised {
            reinitialised: false
        }
    );
    assert_eq!(f.counters().floored_variances, 6);
    assert_eq!(f.counters().renormalised_quaternions, 1);
    let e = f.estimate(0.0).unwrap();
    assert!((e.covariance[(1, 1)] - 1e-8).abs() < 1e-20);
    // A non-positive-definite covariance (correlation > 1) has its correlations dropped.
    let mut m = good(0.1);
    m.covariance[1] = 1.0;
    m.covariance[6] = 1.0;
    f.process(&m).unwrap();
    assert_eq!(f.counters().repaired_covariances, 1);
    // An invalid equivalent pose is dropped, the measurement kept.
    let mut m = good(0.2);
    m.equivalent_poses = vec![Pose {
        position_m: Vector3::zeros(),
        orientation: Quaternion::new(f64::NAN, 0.0, 0.0, 0.0),
    }];
    f.process(&m).unwrap();
    assert_eq!(f.counters().dropped_equivalent_poses, 1);
}

/// Law: a measurement whose covariance carries no information — position 1σ above
/// `max_measurement_std_m` in every direction, or a full pose with attitude 1σ above π in every direction
/// — is rejected and counted (`rejected_uninformative`) and changes nothing: not the state, and not the
/// time of the newest accepted measurement, so the track goes `lost` after `reinit_timeout_s` as if
/// nothing had arrived. Measurements informative in some direction, and the centroid contract (rotation
/// variance ≥ 1e3 on all axes: attitude unmeasured), are still used.
#[test]
fn a_covariance_without_information_is_rejected_and_does_not_keep_the_track_alive() {
    use common::diagonal_pose_covariance;
    let params = Params::default();
    assert_eq!(params.max_measurement_std_m, 1000.0);
    let mut f = PoseFilter::new(&params).unwrap();
    for k in 0..10 {
        f.process(&good(0.1 * k as f64)).unwrap();
    }
    let untouched = f.clone();
    let before = *f.counters();
    let last = f.last_accepted_s().unwrap();
    // The audit's stream: 1e30 on every variance, a position 1 km off, for longer than reinit_timeout_s.
    for k in 0..80 {
        let mut m = good(1.0 + 0.1 * k as f64);
        m.pose.position_m = Vector3::new(1000.0, 0.0, 20.0);
        m.covariance = [0.0; 36];
        for i in 0..6 {
            m.covariance[i * 7] = 1e30;
        }
        let e = f.process(&m).unwrap_err();
        assert!(matches!(e, Rejection::Uninformative(_)), "{e}");
        assert!(e.to_string().contains("max_measurement_std_m"), "{e}");
    }
    let c = *f.counters();
    assert_eq!(c.rejected_uninformative, 80);
    assert_eq!(
        (c.accepted, c.rejected_invalid),
        (before.accepted, before.rejected_invalid)
    );
    assert_eq!(f.last_accepted_s(), Some(last));
    let e = f.estimate(9.0).unwrap();
    assert_eq!(e.status, Status::Lost);
    let u = untouched.estimate(9.0).unwrap();
    assert_eq!((e.state, e.covariance), (u.state, u.covariance));

    // The bounds, each way (a fresh track each time, all within 1 s: never lost).
    let case = |pos_var: [f64; 3], rot_var: [f64; 3]| {
        let mut f = PoseFilter::new(&params).unwrap();
        f.process(&good(0.0)).unwrap();
        let mut m = good(0.1);
        m.covariance = [0.0; 36];
        for i in 0..3 {
            m.covariance[i * 7] = pos_var[i];
            m.covariance[(i + 3) * 7] = rot_var[i];
        }
        f.process(&m)
    };
    let over = 1.01e3 * 1.01e3;
    let under = 0.99e3 * 0.99e3;
    let pi2 = std::f64::consts::PI.powi(2);
    for (pos, rot) in [
        ([over; 3], [1e-6; 3]),       // no position information, whatever the attitude
        ([over; 3], [1e6; 3]),        // a centroid measurement without position information
        ([1e-4; 3], [pi2 * 1.02; 3]), // a full pose whose attitude is no attitude
    ] {
        let r = case(pos, rot);
        assert!(
            matches!(r, Err(Rejection::Uninformative(_))),
            "{pos:?} {rot:?}: {r:?}"
        );
    }
    for (pos, rot) in [
        ([under; 3], [1e-6; 3]),              // just within the bound
        ([1e-4, 1e-4, 1e8], [1e-6; 3]),       // informative across the line of sight
        ([1e-4; 3], [1e6; 3]),                // the centroid contract: attitude unmeasured
        ([1e-4; 3], [1e-6, 1e-6, pi2 * 4.0]), // attitude measured about two axes
        ([1e-4; 3], [pi2 * 0.98; 3]),         // just within π
    ] {
        let r = case(pos, rot);
        assert!(r.is_ok(), "{pos:?} {rot:?}: {r:?}");
    }
    // A correlated covariance is judged by its eigenvalues, not its diagonal: variances 2e6 m² on x and y
    // with correlation 0.9999 leave x - y known to 14 m.
    let mut f = PoseFilter::new(&params).unwrap();
    f.process(&good(0.0)).unwrap();
    let mut m = good(0.1);
    m.covariance = diagonal_pose_covariance(0.0, 1e-3);
    m.covariance[0] = 2e6;
    m.covariance[7] = 2e6;
    m.covariance[14] = 2e6;
    (m.covariance[1], m.covariance[6]) = (0.9999 * 2e6, 0.9999 * 2e6);
    let r = f.process(&m);
    assert!(!matches!(r, Err(Rejection::Uninformative(_))), "{r:?}");
    // The bound is a parameter with a checked range.
    for bad in [0.0, -1.0, f64::NAN, 2e6] {
        let p = Params {
            max_measurement_std_m: bad,
            ..Params::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("max_measurement_std_m"), "{e}");
    }
}

/// Law: measurements delivered out of order within the history window give the same estimate as in order.
#[test]
fn out_of_order_measurements_are_refiltered_to_the_in_order_result() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let noise = Noise::matcher();
    let mut x = truth0();
    let mut ms = vec![];
    for k in 0..60 {
        if k > 0 {
            propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 10);
        }
        ms.push(noise.measure(&mut rng, k as f64 * 0.1, &x.p, &x.q));
    }
    let mut in_order = PoseFilter::new(&Params::default()).unwrap();
    for m in &ms {
        in_order.process(m).unwrap();
    }
    // Swap neighbours and delay every 7th by 0.5 s (5 frames): all within history_s = 1 s.
    let mut shuffled = ms.clone();
    for i in (0..shuffled.len() - 1).step_by(3) {
        shuffled.swap(i, i + 1);
    }
    let mut i = 7;
    while i + 5 < shuffled.len() {
        let m = shuffled.remove(i);
        shuffled.insert(i + 5, m);
        i += 7;
    }
    let mut out_of_order = PoseFilter::new(&Params::default()).unwrap();
    for m in &shuffled {
        out_of_order.process(m).unwrap();
    }
    assert!(out_of_order.counters().refiltered > 20);
    let a = in_order.estimate(6.0).unwrap();
    let b = out_of_order.estimate(6.0).unwrap();
    assert!((a.state.position_m - b.state.position_m).norm() < 1e-9);
    assert!(a.state.attitude.angle_to(&b.state.attitude) < 1e-9);
    assert!((a.covariance - b.covariance).abs().max() < 1e-12);

    // Beyond the window: rejected and counted; a repeated stamp is a duplicate.
    let mut late = ms[40].clone();
    late.stamp_s = ms[59].stamp_s - 1.5;
    assert!(matches!(
        out_of_order.process(&late),
        Err(Rejection::TooOld { .. })
    ));
    assert!(matches!(
        out_of_order.process(&ms[59]),
        Err(Rejection::Duplicate { .. })
    ));
    assert_eq!(out_of_order.counters().rejected_late, 1);
    assert_eq!(out_of_order.counters().duplicates, 1);
    // history_s = 0: every late measurement rejected.
    let mut strict = PoseFilter::new(&Params {
        history_s: 0.0,
        ..Params::default()
    })
    .unwrap();
    strict.process(&ms[1]).unwrap();
    assert!(matches!(
        strict.process(&ms[0]),
        Err(Rejection::TooOld { .. })
    ));
}

/// After reinit_timeout_s without accepted measurements the track is lost; the next valid measurement
/// re-initialises it (even at a pose the gate would reject), and a clock jump back does too.
#[test]
fn reinitialises_after_timeout_and_clock_jump() {
    // Status by measurement count only (the covariance convergence criteria are tested elsewhere).
    let params = Params {
        converged_velocity_sigma_mps: 100.0,
        converged_angular_rate_sigma_radps: 10.0,
        converged_consistent_measurements: 0,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    for k in 0..10 {
        f.process(&good(k as f64 * 0.1)).unwrap();
    }
    assert_eq!(f.estimate(0.95).unwrap().status, Status::Tracking);
    assert_eq!(f.estimate(3.0).unwrap().status, Status::Coasting);
    assert_eq!(f.estimate(6.0).unwrap().status, Status::Lost);
    let mut far = good(6.5);
    far.pose.position_m = Vector3::new(3.0, 1.0, 25.0);
    assert_eq!(
        f.process(&far).unwrap(),
        Accepted::Initialised {
            reinitialised: true
        }
    );
    let e = f.estimate(6.5).unwrap();
    assert_eq!(e.status, Status::Initialising);
    assert!((e.state.position_m - far.pose.position_m).norm() < 1e-12);
    assert_eq!(f.counters().reinitialisations, 1);
    // The clock jumps back by 6.2 s (beyond max(history_s, reinit_timeout_s)) while the track is alive:
    // the first two measurements on the new time line are outlier stamps, the third (stamp_jump_confirmations
    // = 3) re-initialises the track on all three, once.
    for t in [0.3, 0.4] {
        assert!(matches!(
            f.process(&good(t)),
            Err(Rejection::StampJump { .. })
        ));
    }
    assert_eq!(
        f.process(&good(0.5)).unwrap(),
        Accepted::Initialised {
            reinitialised: true
        }
    );
    assert_eq!(f.counters().reinitialisations, 2);
    assert_eq!(f.counters().stamp_jump_reinitialisations, 1);
    assert_eq!(f.counters().rejected_stamp_jump, 2);
    assert_eq!(f.state_time_s(), Some(0.5));
    assert!(matches!(
        f.process(&good(0.6)),
        Ok(Accepted::Updated { .. })
    ));
}

/// 10 Hz measurements of a moving target from `t0_s` on, `n` of them.
fn moving(n: usize, t0_s: f64) -> Vec<PoseMeasurement> {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let noise = Noise::matcher();
    let mut x = truth0();
    let mut ms = vec![];
    for k in 0..n {
        if k > 0 {
            propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 10);
        }
        ms.push(noise.measure(&mut rng, t0_s + k as f64 * 0.1, &x.p, &x.q));
    }
    ms
}

/// Received 50 ms after its stamp.
const LATENCY_S: f64 = 0.05;

/// Law: a single measurement with an outlier stamp (60 s in the future, or zero) while the track is alive
/// changes nothing — every later result and the final estimate equal those of a filter that never saw
/// it — and is counted as a stamp jump; without the protection (stamp_jump_confirmations = 1) it restarts
/// the track (so the law can fail).
#[test]
fn a_lone_outlier_stamp_leaves_a_live_track_alone() {
    let ms = moving(80, 100.0);
    let mut clean = PoseFilter::new(&Params::default()).unwrap();
    let mut hit = PoseFilter::new(&Params::default()).unwrap();
    let mut unprotected = PoseFilter::new(&Params {
        stamp_jump_confirmations: 1,
        ..Params::default()
    })
    .unwrap();
    for (k, m) in ms.iter().enumerate() {
        let now = m.stamp_s + LATENCY_S;
        let r = clean.process_at(m, now);
        assert_eq!(hit.process_at(m, now), r, "frame {k}");
        let _ = unprotected.process_at(m, now);
        if k == 40 || k == 60 {
            let mut outlier = m.clone();
            outlier.stamp_s = if k == 40 { m.stamp_s + 60.0 } else { 0.0 };
            let e = hit.process_at(&outlier, now + 0.01).unwrap_err();
            assert!(
                matches!(
                    e,
                    Rejection::StampJump {
                        seen: 1,
                        needed: 3,
                        ..
                    }
                ),
                "{e}"
            );
            assert!(e.to_string().contains("outlier stamp"), "{e}");
            assert_eq!(
                unprotected.process_at(&outlier, now + 0.01).unwrap(),
                Accepted::Initialised {
                    reinitialised: true
                }
            );
        }
    }
    let a = clean.estimate(108.0).unwrap();
    let b = hit.estimate(108.0).unwrap();
    assert_eq!(a.state.position_m, b.state.position_m);
    assert_eq!(a.state.velocity_mps, b.state.velocity_mps);
    assert_eq!(a.state.inertial_rate_radps, b.state.inertial_rate_radps);
    assert_eq!(a.covariance, b.covariance);
    assert_eq!(a.status, b.status);
    let c = hit.counters();
    assert_eq!(c.rejected_stamp_jump, 2);
    assert_eq!(c.reinitialisations, 0);
    assert_eq!(c.stamp_jump_reinitialisations, 0);
    assert_eq!(c.received, clean.counters().received + 2);
    // The unprotected filter lost its track twice to each outlier (on it, then on the next good one).
    assert_eq!(unprotected.counters().reinitialisations, 4);
    assert_ne!(
        unprotected.estimate(108.0).unwrap().covariance,
        a.covariance
    );
    // `process` (the stamp taken as the processing time) rejects the zero stamp too.
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    for m in &ms[..40] {
        let _ = f.process(m);
    }
    let mut zero = ms[40].clone();
    zero.stamp_s = 0.0;
    assert!(matches!(f.process(&zero), Err(Rejection::StampJump { .. })));
    assert!(!matches!(
        f.process(&ms[40]),
        Ok(Accepted::Initialised { .. })
    ));
    assert_eq!(f.counters().reinitialisations, 0);
}

/// A clock reset or a restarted source: `stamp_jump_confirmations` (3) consecutive measurements agreeing
/// on a new time line (increasing, each within reinit_timeout_s of the previous) re-initialise the track
/// once, on all of them; outlier stamps that are not consecutive, or do not form a time line, never do.
#[test]
fn consecutive_stamps_on_a_new_time_line_reinitialise_once() {
    let ms = moving(40, 100.0);
    let track = |f: &mut PoseFilter| {
        for m in &ms {
            let _ = f.process_at(m, m.stamp_s + LATENCY_S);
        }
    };
    let last = ms[39].stamp_s;
    for (name, offset_s, now_offset_s) in [
        ("restarted source 60 s ahead", 60.0, 0.0),
        ("clock reset to 0 (the receiver's too)", -last, -last),
    ] {
        let mut f = PoseFilter::new(&Params::default()).unwrap();
        track(&mut f);
        let before = *f.counters();
        let new_line: Vec<PoseMeasurement> = moving(10, last + 0.1 + offset_s);
        for (i, m) in new_line.iter().enumerate() {
            let now = last + 0.1 * (i + 1) as f64 + LATENCY_S + now_offset_s;
            let r = f.process_at(m, now);
            match i {
                0 | 1 => assert!(
                    matches!(r, Err(Rejection::StampJump { seen, .. }) if seen as usize == i + 1),
                    "{name}: {r:?}"
                ),
                2 => {
                    assert_eq!(
                        r,
                        Ok(Accepted::Initialised {
                            reinitialised: true
                        }),
                        "{name}"
                    );
                    assert_eq!(f.state_time_s(), Some(m.stamp_s), "{name}");
                }
                _ => assert!(matches!(r, Ok(Accepted::Updated { .. })), "{name}: {r:?}"),
            }
        }
        let c = f.counters();
        assert_eq!(c.reinitialisations - before.reinitialisations, 1, "{name}");
        assert_eq!(c.stamp_jump_reinitialisations, 1, "{name}");
        assert_eq!(c.rejected_stamp_jump, 2, "{name}");
        // The new track follows the new time line.
        let e = f.estimate(new_line[9].stamp_s).unwrap();
        assert!(
            (e.state.position_m - new_line[9].pose.position_m).norm() < 0.05,
            "{name}"
        );
    }

    // Not consecutive (a good measurement between them), or not a time line (the second more than
    // reinit_timeout_s after the first): never re-initialised.
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    track(&mut f);
    let mut t = last;
    for k in 0..6 {
        t += 0.1;
        let mut o = ms[39].clone();
        o.stamp_s = t + 60.0 + if k % 2 == 0 { 0.0 } else { 10.0 * k as f64 };
        assert!(matches!(
            f.process_at(&o, t + LATENCY_S),
            Err(Rejection::StampJump { seen: 1, .. })
        ));
        if k % 3 == 2 {
            t += 0.1;
            let mut g = ms[39].clone();
            g.stamp_s = t;
            let _ = f.process_at(&g, t + LATENCY_S);
        }
    }
    assert_eq!(f.counters().reinitialisations, 0);
    assert_eq!(f.counters().rejected_stamp_jump, 6);
}

/// The documented behaviour for genuine gaps is kept: once no measurement was accepted for
/// reinit_timeout_s (the track is lost at the time the next one is processed), the next measurement
/// re-initialises the track at once, whatever its stamp.
#[test]
fn a_lost_track_is_reinitialised_by_the_next_measurement() {
    let ms = moving(20, 100.0);
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    for m in &ms {
        let _ = f.process_at(m, m.stamp_s + LATENCY_S);
    }
    // 10 s without measurements, then a measurement stamped now.
    let mut after_gap = ms[19].clone();
    after_gap.stamp_s = 112.0;
    assert_eq!(
        f.process_at(&after_gap, 112.0 + LATENCY_S).unwrap(),
        Accepted::Initialised {
            reinitialised: true
        }
    );
    // Lost again (6 s later by the receiver's clock), and the clock went back: re-initialised at once.
    let mut back = ms[0].clone();
    back.stamp_s = 50.0;
    assert_eq!(
        f.process_at(&back, 118.5).unwrap(),
        Accepted::Initialised {
            reinitialised: true
        }
    );
    let c = f.counters();
    assert_eq!(c.reinitialisations, 2);
    assert_eq!(c.stamp_jump_reinitialisations, 0);
    assert_eq!(c.rejected_stamp_jump, 0);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
    /// Law: any arrival order in which no measurement is later than history_s gives exactly the in-order
    /// estimate.
    #[test]
    fn any_arrival_order_within_the_window_equals_in_order(seed in proptest::prelude::any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Noise::matcher();
        let mut x = truth0();
        let mut ms = vec![];
        for k in 0..40 {
            if k > 0 {
                propagate_truth(&mut rng, &mut x, 0.1, LIN_ASD, ANG_ASD, 5);
            }
            ms.push(noise.measure(&mut rng, k as f64 * 0.1, &x.p, &x.q));
        }
        let mut in_order = PoseFilter::new(&Params::default()).unwrap();
        for m in &ms {
            let _ = in_order.process(m);
        }
        let mut arrival: Vec<(f64, usize)> =
            ms.iter().enumerate().map(|(i, m)| (m.stamp_s + rng.random_range(0.0..0.9), i)).collect();
        arrival.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut shuffled = PoseFilter::new(&Params::default()).unwrap();
        for (_, i) in &arrival {
            let _ = shuffled.process(&ms[*i]);
        }
        let a = in_order.estimate(4.0).unwrap();
        let b = shuffled.estimate(4.0).unwrap();
        proptest::prop_assert!((a.state.position_m - b.state.position_m).norm() < 1e-9);
        proptest::prop_assert!(a.state.attitude.angle_to(&b.state.attitude) < 1e-9);
        proptest::prop_assert!((a.covariance - b.covariance).abs().max() < 1e-12);
        proptest::prop_assert_eq!(shuffled.counters().rejected_late, 0);
    }
}

/// Run-time tuning: widening the gate lets through what it rejected before; an invalid value is refused
/// and leaves the filter as it was.
#[test]
fn set_params_retunes_without_losing_the_track() {
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    for k in 0..10 {
        f.process(&good(k as f64 * 0.1)).unwrap();
    }
    let mut jump = good(1.0);
    jump.pose.position_m.x += 0.2;
    assert!(matches!(f.process(&jump), Err(Rejection::Gated { .. })));
    let wide = Params {
        mahalanobis_gate_chi2: 1e6,
        ..Params::default()
    };
    f.set_params(&wide).unwrap();
    jump.stamp_s = 1.1;
    assert!(matches!(f.process(&jump), Ok(Accepted::Updated { .. })));
    let bad = Params {
        reinit_timeout_s: -1.0,
        ..Params::default()
    };
    assert!(f.set_params(&bad).is_err());
    assert_eq!(f.params().mahalanobis_gate_chi2, 1e6);
    assert_eq!(f.counters().initialisations, 1);
}

/// A flipped symmetric pose without its equivalents is gated; the match of the same stamp, which carries
/// them, then replaces it and is used (this is how the node combines `matching/pose` and `matching/match`).
#[test]
fn gated_pose_is_superseded_by_the_match_of_the_same_stamp() {
    let sym = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    for k in 0..10 {
        f.process(&good(k as f64 * 0.1)).unwrap();
    }
    let mut flipped = good(1.0);
    let q = UnitQuaternion::new_normalize(flipped.pose.orientation);
    flipped.pose = Pose::new(flipped.pose.position_m, q * sym);
    assert!(matches!(f.process(&flipped), Err(Rejection::Gated { .. })));
    let mut with_equivalents = flipped.clone();
    with_equivalents.equivalent_poses = vec![flipped.pose, Pose::new(flipped.pose.position_m, q)];
    assert!(matches!(
        f.process(&with_equivalents),
        Ok(Accepted::Updated { pose_index: 1, .. })
    ));
    assert_eq!(f.state_time_s(), Some(1.0));
    // And the pose again (same stamp, now accepted): a duplicate.
    assert!(matches!(
        f.process(&flipped),
        Err(Rejection::Duplicate { .. })
    ));
}

/// Centroid (position-only) measurements — rotation variance 1e6 rad², the coarse contract of
/// docs/architecture.md: they update position and velocity only, never set the attitude, and the Table 1
/// attitude outputs stay unavailable (NaN) until the first full pose measurement initialises the attitude.
#[test]
fn position_only_measurements_never_set_the_attitude() {
    let mut f = PoseFilter::new(&Params::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let v = Vector3::new(0.0, 0.0, -3.0);
    let q_true = UnitQuaternion::from_euler_angles(0.4, -0.2, 1.0);
    let centroid = |rng: &mut ChaCha8Rng, t: f64| {
        let p = Vector3::new(2.0, -1.0, 500.0) + v * t;
        let mut cov = [0.0; 36];
        for i in 0..3 {
            cov[i * 7] = 0.25;
            cov[(i + 3) * 7] = 1e6;
        }
        PoseMeasurement {
            stamp_s: t,
            // A deliberately wrong orientation: it must be ignored.
            pose: Pose::new(
                p + common::gauss3(rng) * 0.5,
                UnitQuaternion::from_euler_angles(3.0, 1.0, -2.0),
            ),
            covariance: cov,
            equivalent_poses: vec![],
            odom_from_reference: None,
        }
    };
    for k in 0..100 {
        f.process(&centroid(&mut rng, k as f64 * 0.1)).unwrap();
    }
    let e = f.estimate(9.9).unwrap();
    assert!(!e.attitude_valid);
    let d = e.docking();
    assert!(d.roll_rad.value.is_nan() && d.yaw_rad.sigma.is_nan());
    assert!(d.attitude_rate_radps.iter().all(|q| q.value.is_nan()));
    assert_eq!(e.pose_covariance()[21], 1e6);
    assert!(
        (d.range_rate_mps.value + 3.0).abs() < 0.1,
        "{:?}",
        d.range_rate_mps
    );
    assert!(
        (e.state.position_m - (Vector3::new(2.0, -1.0, 500.0) + v * 9.9)).norm() < 0.5,
        "{:?}",
        e.state.position_m
    );
    // Converged on velocity alone (tracking), position-only updates counted.
    assert_eq!(e.status, Status::Tracking);
    assert_eq!(f.counters().position_only_updates, 99);
    assert_eq!(f.counters().accepted, 100);
    // The first full measurement initialises the attitude (and keeps the position track).
    let t = 10.0;
    let p = Vector3::new(2.0, -1.0, 500.0) + v * t;
    let mut m = Noise::matcher().measure(&mut rng, t, &p, &q_true);
    m.covariance[0] = 0.25;
    m.covariance[7] = 0.25;
    m.covariance[14] = 0.25;
    assert!(matches!(f.process(&m), Ok(Accepted::Updated { .. })));
    let e = f.estimate(t).unwrap();
    assert!(e.attitude_valid);
    assert_eq!(f.counters().attitude_initialisations, 1);
    assert!(e.state.attitude.angle_to(&q_true) < 0.01);
    assert!(!e.docking().roll_rad.value.is_nan());
    // The rate is not yet known: initialising again until it converges.
    assert_eq!(e.status, Status::Initialising);
    assert!((e.docking().range_rate_mps.value + 3.0).abs() < 0.1);
}

/// Convergence also needs `converged_consistent_measurements` full-pose innovations in a row within
/// `converged_innovation_chi2`: with loose covariance criteria and 3 measurements for tracking, the
/// status stays initialising until the run of 10 consistent (noise-free) measurements is complete.
#[test]
fn convergence_waits_for_a_run_of_consistent_innovations() {
    let params = Params {
        converged_velocity_sigma_mps: 100.0,
        converged_angular_rate_sigma_radps: 10.0,
        tracking_after_measurements: 3,
        converged_consistent_measurements: 10,
        ..Params::default()
    };
    let mut f = PoseFilter::new(&params).unwrap();
    // The first measurement initialises (no innovation); updates 1..=9 are nine consistent ones.
    for k in 0..10 {
        f.process(&good(k as f64 * 0.1)).unwrap();
    }
    assert_eq!(f.estimate(0.95).unwrap().status, Status::Initialising);
    f.process(&good(1.0)).unwrap();
    assert_eq!(f.estimate(1.05).unwrap().status, Status::Tracking);
}
