//! Motion models: Clohessy–Wiltshire closed form, glideslope, tumble, attitude track.
#![allow(clippy::unwrap_used)]

use nalgebra::{UnitQuaternion, Vector3};
use scanner_driver::motion::*;

#[test]
fn clohessy_wiltshire_solution_satisfies_the_hill_equations() {
    let n = 0.00113;
    let (p0, v0) = (
        Vector3::new(15.0, -3.0, 2.0),
        Vector3::new(-0.05, 0.02, 0.01),
    );
    let (p, v) = cw_state(p0, v0, n, 0.0);
    assert!((p - p0).norm() < 1e-12 && (v - v0).norm() < 1e-12);
    for t in [10.0, 500.0, 3000.0] {
        let h = 0.01;
        let (_, va) = cw_state(p0, v0, n, t - h);
        let (pm, vm) = cw_state(p0, v0, n, t);
        let (_, vb) = cw_state(p0, v0, n, t + h);
        let (pa, _) = cw_state(p0, v0, n, t - h);
        let (pb, _) = cw_state(p0, v0, n, t + h);
        assert!(
            ((pb - pa) / (2.0 * h) - vm).norm() < 1e-6,
            "velocity is the derivative of position"
        );
        let acc = (vb - va) / (2.0 * h);
        let expect = Vector3::new(
            3.0 * n * n * pm.x + 2.0 * n * vm.y,
            -2.0 * n * vm.x,
            -n * n * pm.z,
        );
        assert!((acc - expect).norm() < 1e-9, "t {t}: {acc} vs {expect}");
    }
    // n = 0 is free drift.
    let (p, _) = cw_state(p0, v0, 0.0, 10.0);
    assert!((p - (p0 + v0 * 10.0)).norm() < 1e-12);
}

#[test]
fn glideslope_starts_and_ends_where_told() {
    let g = Translation::Glideslope {
        start_position_m: [100.0, 0.0, 0.45],
        final_position_m: [3.55, 0.0, 0.45],
        time_constant_s: 80.0,
    };
    let (p, v) = g.state(0.0);
    assert!((p - Vector3::new(100.0, 0.0, 0.45)).norm() < 1e-12);
    assert!((v.x + (100.0 - 3.55) / 80.0).abs() < 1e-12);
    let (p, _) = g.state(80.0 * 20.0);
    assert!((p.x - 3.55).abs() < 1e-6);
}

#[test]
fn tumble_rotates_at_the_body_rate() {
    let a = Attitude {
        rpy_rad: [0.2, -0.3, 1.0],
        angular_velocity_rad_s: [0.03, 0.05, 0.08],
    };
    let (q0, q1) = (a.at(1.0), a.at(1.5));
    let w = (q0.inverse() * q1).scaled_axis() / 0.5;
    assert!((w - Vector3::new(0.03, 0.05, 0.08)).norm() < 1e-12);
}

#[test]
fn attitude_track_interpolates_and_refuses_bad_samples() {
    let mut t = AttitudeTrack::new(8);
    assert!(t.at(0.0).is_none());
    let q1 = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2);
    t.push(0.0, [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.2]).unwrap();
    t.push(1.0, [q1.i, q1.j, q1.k, q1.w], [0.0, 0.0, 0.2])
        .unwrap();
    let mid = t.at(0.5).unwrap();
    assert!((mid.euler_angles().2 - 0.1).abs() < 1e-12);
    // Extrapolation with the last rate (within the staleness limit, 0.5 s by default).
    assert!((t.at(1.3).unwrap().euler_angles().2 - 0.26).abs() < 1e-12);
    assert_eq!(
        t.push(0.5, [0.0, 0.0, 0.0, 1.0], [0.0; 3]),
        Err(AttitudeSampleError::OutOfOrder(0.5))
    );
    assert_eq!(
        t.push(2.0, [0.0, f64::NAN, 0.0, 1.0], [0.0; 3]),
        Err(AttitudeSampleError::NonFinite)
    );
    assert_eq!(
        t.push(2.0, [0.0; 4], [0.0; 3]),
        Err(AttitudeSampleError::ZeroQuaternion)
    );
    for k in 0..20 {
        t.push(2.0 + k as f64, [0.0, 0.0, 0.0, 1.0], [0.0; 3])
            .unwrap();
    }
    assert_eq!(t.len(), 8);
}

fn yaw(q: [f64; 4]) -> f64 {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]))
        .euler_angles()
        .2
}

fn yaw_xyzw(yaw_rad: f64) -> [f64; 4] {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad);
    [q.i, q.j, q.k, q.w]
}

#[test]
fn a_sample_stamped_in_the_future_does_not_lock_the_track() {
    // 100 Hz yaw at 0.1 rad/s, one sample stamped 1e6 s ahead, then the stream goes on.
    let mut t = AttitudeTrack::new(64).with_limits(0.5, 2.0);
    for k in 0..100 {
        let ts = k as f64 * 0.01;
        assert_eq!(
            t.push(ts, yaw_xyzw(0.1 * ts), [0.0, 0.0, 0.1]),
            Ok(AttitudePush::Appended)
        );
    }
    assert_eq!(
        t.push(1e6, yaw_xyzw(0.0), [0.0; 3]),
        Ok(AttitudePush::Appended),
        "in order: accepted"
    );
    assert_eq!(
        t.push(1.0, yaw_xyzw(0.1), [0.0, 0.0, 0.1]),
        Ok(AttitudePush::Restarted {
            previous_newest_s: 1e6,
            dropped: 64
        }),
        "1e6 s older than the newest held: a clock jump restarts the track"
    );
    assert_eq!(t.len(), 1);
    for k in 1..50 {
        let ts = 1.0 + k as f64 * 0.01;
        assert_eq!(
            t.push(ts, yaw_xyzw(0.1 * ts), [0.0, 0.0, 0.1]),
            Ok(AttitudePush::Appended),
            "every later sample is accepted again"
        );
    }
    let q = t.at(1.255).unwrap();
    assert!((q.euler_angles().2 - 0.1255).abs() < 1e-9, "{q}");
    let s = t.sample(1.255).unwrap();
    assert!(s.gap_s == 0.0 && !s.stale);
}

#[test]
fn slightly_out_of_order_samples_are_refused_and_jumps_back_restart() {
    let mut t = AttitudeTrack::new(16).with_limits(0.5, 2.0);
    for ts in [10.0, 10.1, 10.2] {
        t.push(ts, yaw_xyzw(ts), [0.0; 3]).unwrap();
    }
    // Older by 0.15 s and by exactly the limit: refused, the track is unchanged.
    for ts in [10.05, 8.2] {
        assert_eq!(
            t.push(ts, yaw_xyzw(0.0), [0.0; 3]),
            Err(AttitudeSampleError::OutOfOrder(ts))
        );
    }
    assert_eq!(t.len(), 3);
    assert!((t.at(10.2).unwrap().euler_angles().2 - yaw(yaw_xyzw(10.2))).abs() < 1e-12);
    // Older by more than the limit (a bag loop back to its start): restart from it.
    assert_eq!(
        t.push(8.1, yaw_xyzw(0.3), [0.0; 3]),
        Ok(AttitudePush::Restarted {
            previous_newest_s: 10.2,
            dropped: 3
        })
    );
    assert_eq!(t.len(), 1);
    assert!((t.at(8.1).unwrap().euler_angles().2 - 0.3).abs() < 1e-12);
    // The restarted track refuses samples older than its new newest again.
    assert_eq!(
        t.push(8.0, yaw_xyzw(0.0), [0.0; 3]),
        Err(AttitudeSampleError::OutOfOrder(8.0))
    );
}

#[test]
fn attitude_is_held_beyond_the_staleness_limit() {
    let rate = 0.2;
    let mut t = AttitudeTrack::new(64).with_limits(0.5, 2.0);
    for k in 0..=10 {
        let ts = k as f64 * 0.1;
        t.push(ts, yaw_xyzw(rate * ts), [0.0, 0.0, rate]).unwrap();
    }
    assert_eq!(t.timeout_s(), 0.5);
    // Within the limit: extrapolated with the last rate, not stale.
    let s = t.sample(1.4).unwrap();
    assert!((s.rotation.euler_angles().2 - rate * 1.4).abs() < 1e-12);
    assert!((s.gap_s - 0.4).abs() < 1e-12 && !s.stale);
    // Beyond it: held at the attitude reached at the limit, for ever, and stale.
    let held = rate * 1.5;
    for ts in [1.6, 3.0, 100.0, 1e6] {
        let s = t.sample(ts).unwrap();
        assert!(
            (s.rotation.euler_angles().2 - held).abs() < 1e-12,
            "t {ts}: yaw {} (held {held})",
            s.rotation.euler_angles().2
        );
        assert!(
            s.stale && (s.gap_s - (ts - 1.0)).abs() < 1e-6,
            "t {ts}: {s:?}"
        );
    }
    // Before the oldest sample: the same limit backwards.
    let s = t.sample(-3.0).unwrap();
    assert!((s.rotation.euler_angles().2 + rate * 0.5).abs() < 1e-12 && s.stale);
    // A new sample makes it fresh again.
    t.push(3.0, yaw_xyzw(0.7), [0.0; 3]).unwrap();
    let s = t.sample(3.1).unwrap();
    assert!(!s.stale && (s.rotation.euler_angles().2 - 0.7).abs() < 1e-12);
}

#[test]
fn platform_profile_is_offset_plus_rate_plus_sine() {
    let p = PlatformProfile {
        offset_rpy_rad: [0.01, 0.0, 0.0],
        rate_rpy_rad_s: [0.0, 0.0, 0.1],
        amplitude_rpy_rad: [0.0, 0.02, 0.0],
        frequency_hz: [0.0, 0.25, 0.0],
        phase_rad: [0.0; 3],
    };
    let (r, pi, y) = p.at(1.0).euler_angles();
    assert!((r - 0.01).abs() < 1e-12 && (pi - 0.02).abs() < 1e-12 && (y - 0.1).abs() < 1e-12);
}
