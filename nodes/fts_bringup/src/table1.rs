//! The paper's Table 1: docking-sensor requirements, and the accumulation of achieved errors.
//!
//! Requirements (JSC cooperative docking goals adopted by the paper), in SI:
//!
//! | quantity | requirement |
//! |---|---|
//! | range | 1 % of range, down to 0.016 ft (4.88 mm) |
//! | range rate | 0.7 % of range^(1/3) (range in ft, result in ft/s), down to 0.01 ft/s (3.05 mm/s) |
//! | bearing (azimuth, elevation) | 0.05 deg |
//! | bearing rate | 0.003 deg/s |
//! | roll, pitch, yaw | 0.3 deg within 100 ft (30.48 m) |
//! | attitude rate | 0.01 deg/s within 100 ft |
//!
//! Attitude errors are the components, on the target body axes x (roll), y (pitch) and z (yaw),
//! of the rotation vector of `truth⁻¹ · estimate`: the small-angle roll/pitch/yaw errors. Unlike
//! differences of Euler angles they stay meaningful at every attitude (±180 deg in every axis,
//! through pitch ±90 deg). Attitude-rate error is the norm of the body-rate error vector.
//!
//! Estimates are evaluated once the filter has converged: samples whose status is
//! `initialising` or `lost` are recorded in the report but left out of the statistics (their
//! number is reported). Every row, the attitude rate included, is scored over the same converged
//! samples; the filter's own status decides (pose_kalman reports a track converged only after
//! `converged_consistent_measurements`, 3 s of consistent frames, the time its rate needs).
//! For a symmetric target the truth is the equivalent pose nearest the
//! estimate ([`errors_symmetric`]).
//!
//! A quantity passes when the RMS of error / requirement over its evaluated samples is ≤ 1 (its
//! RMS error meets the requirement); the report also gives RMS and max errors, the 95th
//! percentile and the fraction of samples within the requirement.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

/// One foot [m].
pub const FOOT_M: f64 = 0.3048;
/// Range within which attitude accuracy is required (100 ft) [m].
pub const ATTITUDE_RANGE_M: f64 = 100.0 * FOOT_M;

/// The Table 1 quantities, in report order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Quantity {
    /// Range [m].
    Range,
    /// Range rate [m/s].
    RangeRate,
    /// Azimuth bearing [rad].
    Azimuth,
    /// Elevation bearing [rad].
    Elevation,
    /// Azimuth rate [rad/s].
    AzimuthRate,
    /// Elevation rate [rad/s].
    ElevationRate,
    /// Roll error about target x [rad].
    Roll,
    /// Pitch error about target y [rad].
    Pitch,
    /// Yaw error about target z [rad].
    Yaw,
    /// Attitude rate (norm of body-rate error) [rad/s].
    AttitudeRate,
}

impl Quantity {
    /// All quantities in report order.
    pub const ALL: [Quantity; 10] = [
        Quantity::Range,
        Quantity::RangeRate,
        Quantity::Azimuth,
        Quantity::Elevation,
        Quantity::AzimuthRate,
        Quantity::ElevationRate,
        Quantity::Roll,
        Quantity::Pitch,
        Quantity::Yaw,
        Quantity::AttitudeRate,
    ];

    /// Name in the report.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::Range => "range",
            Quantity::RangeRate => "range rate",
            Quantity::Azimuth => "bearing (azimuth)",
            Quantity::Elevation => "bearing (elevation)",
            Quantity::AzimuthRate => "bearing rate (az)",
            Quantity::ElevationRate => "bearing rate (el)",
            Quantity::Roll => "roll",
            Quantity::Pitch => "pitch",
            Quantity::Yaw => "yaw",
            Quantity::AttitudeRate => "attitude rate",
        }
    }

    /// Display unit and the factor from SI to it.
    pub fn display_unit(self) -> (&'static str, f64) {
        match self {
            Quantity::Range => ("m", 1.0),
            Quantity::RangeRate => ("m/s", 1.0),
            Quantity::Azimuth
            | Quantity::Elevation
            | Quantity::Roll
            | Quantity::Pitch
            | Quantity::Yaw => ("deg", 180.0 / std::f64::consts::PI),
            Quantity::AzimuthRate | Quantity::ElevationRate | Quantity::AttitudeRate => {
                ("deg/s", 180.0 / std::f64::consts::PI)
            }
        }
    }

    /// The requirement at range `range_m`, in SI; `None` where Table 1 sets none (attitude
    /// beyond 100 ft).
    pub fn requirement(self, range_m: f64) -> Option<f64> {
        let deg = std::f64::consts::PI / 180.0;
        match self {
            Quantity::Range => Some((0.01 * range_m).max(0.016 * FOOT_M)),
            Quantity::RangeRate => {
                let range_ft = range_m.max(0.0) / FOOT_M;
                Some((0.007 * range_ft.cbrt() * FOOT_M).max(0.01 * FOOT_M))
            }
            Quantity::Azimuth | Quantity::Elevation => Some(0.05 * deg),
            Quantity::AzimuthRate | Quantity::ElevationRate => Some(0.003 * deg),
            Quantity::Roll | Quantity::Pitch | Quantity::Yaw => {
                (range_m <= ATTITUDE_RANGE_M).then_some(0.3 * deg)
            }
            Quantity::AttitudeRate => (range_m <= ATTITUDE_RANGE_M).then_some(0.01 * deg),
        }
    }

    /// The requirement as Table 1 writes it.
    pub fn requirement_text(self) -> &'static str {
        match self {
            Quantity::Range => "1% of range, >= 0.016 ft",
            Quantity::RangeRate => "0.7%*R^(1/3), >= 0.01 ft/s",
            Quantity::Azimuth | Quantity::Elevation => "0.05 deg",
            Quantity::AzimuthRate | Quantity::ElevationRate => "0.003 deg/s",
            Quantity::Roll | Quantity::Pitch | Quantity::Yaw => "0.3 deg within 100 ft",
            Quantity::AttitudeRate => "0.01 deg/s within 100 ft",
        }
    }
}

/// The relative state of the target in the scanner optical frame, as Table 1 needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelativeState {
    /// Target origin in the scanner optical frame [m].
    pub position_m: Vector3<f64>,
    /// Its velocity [m/s].
    pub velocity_mps: Vector3<f64>,
    /// `scanner_from_target`.
    pub attitude: UnitQuaternion<f64>,
    /// Target angular velocity in its body frame [rad/s].
    pub body_rate_radps: Vector3<f64>,
}

/// `[range, range rate, azimuth, elevation, azimuth rate, elevation rate]` of a state, with the
/// bearing convention of `DockingState.msg` (azimuth = atan2(x, z), elevation = atan2(-y, √(x²+z²))).
pub fn bearing_values(s: &RelativeState) -> [f64; 6] {
    // The filter's own Table 1 formulas (one definition for estimate and truth alike).
    let v = pose_kalman::table1_values(
        &s.position_m,
        &s.velocity_mps,
        &s.attitude,
        &s.body_rate_radps,
        &UnitQuaternion::identity(),
    );
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

/// Closes a set of body-frame symmetry rotations under composition (with the identity), so that
/// every pose equivalent to the truth is considered; at most 64 elements.
pub fn symmetry_group(generators: &[UnitQuaternion<f64>]) -> Vec<UnitQuaternion<f64>> {
    let mut group = vec![UnitQuaternion::identity()];
    let same = |a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>| a.angle_to(b) < 1e-6;
    let mut grew = true;
    while grew && group.len() < 64 {
        grew = false;
        let snapshot = group.clone();
        for a in &snapshot {
            for g in generators {
                let c = a * g;
                if !group.iter().any(|x| same(x, &c)) {
                    group.push(c);
                    grew = true;
                }
            }
        }
    }
    group
}

/// Like [`errors`], against the truth pose nearest the estimate among those equivalent under the
/// target model's symmetry (`truth · S` for S in `symmetry`, e.g. a strut turned end for end):
/// a symmetric object's pose is only defined up to its symmetry.
pub fn errors_symmetric(
    estimate: &RelativeState,
    truth: &RelativeState,
    symmetry: &[UnitQuaternion<f64>],
) -> (f64, [f64; 10]) {
    let best = symmetry
        .iter()
        .map(|s| RelativeState {
            attitude: truth.attitude * s,
            body_rate_radps: s.inverse() * truth.body_rate_radps,
            ..*truth
        })
        .min_by(|a, b| {
            estimate
                .attitude
                .angle_to(&a.attitude)
                .total_cmp(&estimate.attitude.angle_to(&b.attitude))
        })
        .unwrap_or(*truth);
    errors(estimate, &best)
}

/// The Table 1 errors of `estimate` against `truth`, and the true range they are judged at.
pub fn errors(estimate: &RelativeState, truth: &RelativeState) -> (f64, [f64; 10]) {
    let (e, t) = (bearing_values(estimate), bearing_values(truth));
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let att = (truth.attitude.inverse() * estimate.attitude).scaled_axis();
    let rate = (estimate.body_rate_radps - truth.body_rate_radps).norm();
    (
        t[0],
        [
            e[0] - t[0],
            e[1] - t[1],
            wrap(e[2] - t[2]),
            wrap(e[3] - t[3]),
            e[4] - t[4],
            e[5] - t[5],
            att.x,
            att.y,
            att.z,
            rate,
        ],
    )
}

/// Achieved accuracy of one quantity.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QuantityStats {
    /// Samples evaluated (those where Table 1 sets a requirement).
    pub samples: usize,
    /// RMS error [SI].
    pub rms: f64,
    /// Max |error| [SI].
    pub max_abs: f64,
    /// 95th percentile of |error| [SI].
    pub p95_abs: f64,
    /// RMS of error / requirement.
    pub rms_normalised: f64,
    /// Fraction of samples with |error| ≤ requirement.
    pub fraction_within: f64,
    /// Requirement at the median evaluated range [SI].
    pub typical_requirement: f64,
    /// rms_normalised ≤ 1.
    pub pass: bool,
}

/// Accumulates errors over a run.
#[derive(Clone, Debug, Default)]
pub struct Table1Accumulator {
    samples: Vec<Vec<(f64, f64)>>, // per quantity: (error, requirement)
}

impl Table1Accumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Table1Accumulator {
            samples: vec![Vec::new(); Quantity::ALL.len()],
        }
    }

    /// Adds the errors of one estimate (from [`errors`]) at true range `range_m`.
    pub fn add(&mut self, range_m: f64, errors: &[f64; 10]) {
        for (i, q) in Quantity::ALL.iter().enumerate() {
            if let Some(req) = q.requirement(range_m)
                && errors[i].is_finite()
            {
                self.samples[i].push((errors[i], req));
            }
        }
    }

    /// Statistics of every quantity, in [`Quantity::ALL`] order.
    pub fn stats(&self) -> Vec<(Quantity, QuantityStats)> {
        Quantity::ALL
            .iter()
            .zip(&self.samples)
            .map(|(q, s)| {
                if s.is_empty() {
                    return (*q, QuantityStats::default());
                }
                let n = s.len() as f64;
                let rms = (s.iter().map(|(e, _)| e * e).sum::<f64>() / n).sqrt();
                let rmsn = (s.iter().map(|(e, r)| (e / r).powi(2)).sum::<f64>() / n).sqrt();
                let mut abs: Vec<f64> = s.iter().map(|(e, _)| e.abs()).collect();
                abs.sort_by(f64::total_cmp);
                let mut reqs: Vec<f64> = s.iter().map(|(_, r)| *r).collect();
                reqs.sort_by(f64::total_cmp);
                let p95 = abs[((abs.len() - 1) as f64 * 0.95).round() as usize];
                (
                    *q,
                    QuantityStats {
                        samples: s.len(),
                        rms,
                        max_abs: *abs.last().unwrap_or(&0.0),
                        p95_abs: p95,
                        rms_normalised: rmsn,
                        fraction_within: s.iter().filter(|(e, r)| e.abs() <= *r).count() as f64 / n,
                        typical_requirement: reqs[reqs.len() / 2],
                        pass: rmsn <= 1.0,
                    },
                )
            })
            .collect()
    }

    /// The table as text.
    pub fn render(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<20} {:<28} {:>8} {:>12} {:>12} {:>12} {:>8}  result",
            "quantity",
            "requirement (Table 1)",
            "samples",
            "req@median",
            "RMS error",
            "max error",
            "within",
        );
        for (q, s) in self.stats() {
            let (unit, k) = q.display_unit();
            let verdict = if s.samples == 0 {
                "n/a"
            } else if s.pass {
                "PASS"
            } else {
                "FAIL"
            };
            let _ = writeln!(
                out,
                "{:<20} {:<28} {:>8} {:>9.4} {:<3}{:>9.4} {:<3}{:>9.4} {:<3}{:>7.1}%  {}",
                q.label(),
                q.requirement_text(),
                s.samples,
                s.typical_requirement * k,
                unit,
                s.rms * k,
                unit,
                s.max_abs * k,
                unit,
                s.fraction_within * 100.0,
                verdict
            );
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn requirements_match_table_1() {
        assert_relative_eq!(Quantity::Range.requirement(100.0).unwrap(), 1.0);
        assert_relative_eq!(Quantity::Range.requirement(0.1).unwrap(), 0.016 * FOOT_M);
        // 100 ft: 0.7% * 100^(1/3) ft/s = 0.03249 ft/s.
        assert_relative_eq!(
            Quantity::RangeRate.requirement(30.48).unwrap(),
            0.007 * 100f64.cbrt() * FOOT_M,
            epsilon = 1e-12
        );
        assert_relative_eq!(Quantity::RangeRate.requirement(0.3).unwrap(), 0.01 * FOOT_M);
        assert!(Quantity::Roll.requirement(31.0).is_none());
        assert_relative_eq!(
            Quantity::Yaw.requirement(30.0).unwrap(),
            0.3f64.to_radians()
        );
    }

    #[test]
    fn attitude_errors_are_body_axis_small_angles_at_any_attitude() {
        // Truth pitched by 90 deg (Euler singular); estimate off by 0.1 deg about body x.
        let truth_q = UnitQuaternion::from_euler_angles(0.3, std::f64::consts::FRAC_PI_2, -2.0);
        let est_q = truth_q * UnitQuaternion::from_euler_angles(0.1f64.to_radians(), 0.0, 0.0);
        let s = |q| RelativeState {
            position_m: Vector3::new(0.0, 0.0, 10.0),
            velocity_mps: Vector3::zeros(),
            attitude: q,
            body_rate_radps: Vector3::zeros(),
        };
        let (_, e) = errors(&s(est_q), &s(truth_q));
        assert_relative_eq!(e[6], 0.1f64.to_radians(), epsilon = 1e-12);
        assert!(e[7].abs() < 1e-12 && e[8].abs() < 1e-12);
    }

    #[test]
    fn symmetric_truth_is_the_nearest_equivalent() {
        let flip = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
        let group = symmetry_group(&[flip]);
        assert_eq!(group.len(), 2);
        let s = |q| RelativeState {
            position_m: Vector3::new(0.0, 0.0, 10.0),
            velocity_mps: Vector3::zeros(),
            attitude: q,
            body_rate_radps: Vector3::new(0.1, 0.0, 0.0),
        };
        let truth = s(UnitQuaternion::identity());
        let mut est = s(flip);
        est.body_rate_radps = flip.inverse() * truth.body_rate_radps;
        let (_, e) = errors_symmetric(&est, &truth, &group);
        assert!(e[6].abs() < 1e-12 && e[9] < 1e-12, "{e:?}");
        let (_, plain) = errors(&est, &truth);
        assert!((plain[6].abs() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn bearing_and_rates_follow_the_scan_model() {
        let t = RelativeState {
            position_m: Vector3::new(1.0, 0.0, 10.0),
            velocity_mps: Vector3::new(0.0, 0.0, -1.0),
            attitude: UnitQuaternion::identity(),
            body_rate_radps: Vector3::zeros(),
        };
        let mut e = t;
        e.position_m.x += 0.01;
        let (r, err) = errors(&e, &t);
        assert_relative_eq!(r, 101f64.sqrt());
        assert_relative_eq!(
            err[2],
            (1.01f64).atan2(10.0) - 1f64.atan2(10.0),
            epsilon = 1e-12
        );
        let mut acc = Table1Accumulator::new();
        acc.add(r, &err);
        let stats = acc.stats();
        assert!(stats[0].1.pass);
        assert!(
            !stats[2].1.pass,
            "a 0.057 deg bearing error fails the 0.05 deg requirement"
        );
    }
}
