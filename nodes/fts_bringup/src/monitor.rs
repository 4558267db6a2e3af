//! The demo monitor's logic, apart from ROS: pairs filter outputs with simulation truth,
//! accumulates the report and formats the progress line.
//!
//! Truth (`/fts/sim/target_truth`, one per frame at its mid-scan stamp) is compared with the filtered
//! state *after* the filter has taken that frame's measurement, as in-process (`pipeline.rs`: the
//! filtered state at the frame stamp): the truth waits for the first filter output
//! (`/fts/target/odometry`) whose docking state of the same stamp (`/fts/target/docking_state`) reports
//! a last measurement at or after the truth stamp (`stamp - time_since_measurement_s`), and that
//! estimate is carried back to the truth stamp. The 50 Hz outputs stamped near the truth stamp but
//! published before the frame reached the filter are predictions from the previous frame: paired with
//! them, a braking approach's range rate lagged by one frame of deceleration.
//!
//! Carry-back: the filter's own constant-velocity prediction, run backwards. With the platform's TF
//! (`/tf` `odom → base_link`, `/tf_static` down to `scanner_optical_frame`; the frames pose_kalman
//! stabilises with, [`pose_kalman::Params::platform_frame`]) the output is taken into `odom` with the
//! platform's motion at its stamp, moved at constant velocity and constant inertial body rate in
//! `odom`, and expressed in the scanner frame again with the platform's motion at the truth stamp —
//! the inverse of what the stabilised filter did between the two stamps, so the scanner frame's
//! rotation (the platform rolls, pitches and yaws) enters exactly as in-process
//! (`filter.estimate_in_reference` at the frame stamp). A straight line in the rotating scanner frame
//! kept the platform's angular velocity of the output stamp: the docking demo's platform accelerates
//! by up to ~1e-3 rad/s², 70 ms of it ~0.004 deg/s of bearing rate. Without any platform TF (the
//! filter then runs unstabilised, in the scanner frame) the carry-back is the straight line in the
//! scanner frame, as that filter's prediction is.

use crate::report::{ClearanceRecord, EstimateRecord, RunReport};
use crate::table1::{RelativeState, errors};
use fts_msgs::msg::{DockingState, ObstacleReport};
use fts_msgs::nav_msgs::Odometry;
use fts_msgs::tf2_msgs::TFMessage;
use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{AttitudeUnavailable, PlatformMotion, PlatformTransforms};
use std::collections::VecDeque;

/// Relative state from an odometry message (pose in the header frame, twist in the child frame,
/// as `nav_msgs/Odometry` defines). `None` if the pose is invalid.
pub fn state_from_odometry(o: &Odometry) -> Option<RelativeState> {
    let iso = o.pose.pose.to_isometry()?;
    let v_body: Vector3<f64> = o.twist.twist.linear.into();
    Some(RelativeState {
        position_m: iso.translation.vector,
        velocity_mps: iso.rotation * v_body,
        attitude: iso.rotation,
        body_rate_radps: o.twist.twist.angular.into(),
    })
}

/// A straight line in the scanner frame over `dt` [s] (constant velocity and relative body rate there):
/// the unstabilised filter's prediction.
fn propagate(s: &RelativeState, dt: f64) -> RelativeState {
    RelativeState {
        position_m: s.position_m + s.velocity_mps * dt,
        attitude: s.attitude * UnitQuaternion::from_scaled_axis(s.body_rate_radps * dt),
        ..*s
    }
}

/// The target's state in the platform-stabilised frame `odom` (axes and origin of odom).
#[derive(Clone, Copy, Debug)]
struct OdomState {
    /// Target origin in odom [m].
    position_m: Vector3<f64>,
    /// Its velocity relative to odom, odom axes [m/s].
    velocity_mps: Vector3<f64>,
    /// `odom_from_target`.
    attitude: UnitQuaternion<f64>,
    /// Target angular velocity relative to odom, target body axes [rad/s].
    inertial_rate_radps: Vector3<f64>,
}

/// A scanner-frame state in odom, given the platform's motion `m` at its time: the inverse of
/// [`from_odom`] (and of `pose_kalman::Estimate::to_reference`): `p_o = t + R p`,
/// `v_o = R (v + (Rᵀω) × p) + u`, `q_o = R q`, inertial body rate `w + q⁻¹ Rᵀ ω`.
fn to_odom(s: &RelativeState, m: &PlatformMotion) -> OdomState {
    let t = &m.odom_from_reference;
    let w_ref = t.rotation.inverse() * m.angular_velocity_radps;
    OdomState {
        position_m: t.translation.vector + t.rotation * s.position_m,
        velocity_mps: t.rotation * (s.velocity_mps + w_ref.cross(&s.position_m))
            + m.linear_velocity_mps,
        attitude: t.rotation * s.attitude,
        inertial_rate_radps: s.body_rate_radps + s.attitude.inverse() * w_ref,
    }
}

/// An odom state in the scanner frame, given the platform's motion `m` at its time (as
/// `pose_kalman::Estimate::to_reference`): `p = Rᵀ (p_o - t)`, `v = Rᵀ (v_o - u) - (Rᵀω) × p`,
/// `q = Rᵀ q_o`, relative body rate `w_i - q⁻¹ Rᵀ ω`.
fn from_odom(o: &OdomState, m: &PlatformMotion) -> RelativeState {
    let t = &m.odom_from_reference;
    let rt = t.rotation.inverse();
    let w_ref = rt * m.angular_velocity_radps;
    let p = rt * (o.position_m - t.translation.vector);
    let q = rt * o.attitude;
    RelativeState {
        position_m: p,
        velocity_mps: rt * (o.velocity_mps - m.linear_velocity_mps) - w_ref.cross(&p),
        attitude: q,
        body_rate_radps: o.inertial_rate_radps - q.inverse() * w_ref,
    }
}

/// Constant velocity and constant body rate in odom over `dt` [s]: the stabilised filter's
/// (constant-velocity model) prediction.
fn propagate_odom(o: &OdomState, dt: f64) -> OdomState {
    OdomState {
        position_m: o.position_m + o.velocity_mps * dt,
        attitude: o.attitude * UnitQuaternion::from_scaled_axis(o.inertial_rate_radps * dt),
        ..*o
    }
}

/// `[range, range rate, az, el, az rate, el rate, roll, pitch, yaw]` of a state (attitude as
/// the `scanner_from_target` Euler angles of nalgebra's roll-pitch-yaw convention).
pub fn table_values(s: &RelativeState) -> [f64; 9] {
    let b = crate::table1::bearing_values(s);
    let (roll, pitch, yaw) = s.attitude.euler_angles();
    [b[0], b[1], b[2], b[3], b[4], b[5], roll, pitch, yaw]
}

/// Longest wait of a truth sample for the filter output that has taken its frame [s] (beyond it, e.g.
/// the frame's measurement was rejected, the sample is not scored).
pub const MAX_PAIRING_DELAY_S: f64 = 0.5;

/// Accumulates a demo run.
pub struct Monitor {
    start_s: Option<f64>,
    estimates: VecDeque<(f64, RelativeState, [f64; 36])>,
    /// Docking states by stamp (the filter output's stamp), for the last measurement time and 1σ.
    docking: VecDeque<DockingState>,
    /// Truth samples waiting for the filter output that has taken their frame.
    pending_truth: VecDeque<(f64, RelativeState)>,
    /// Truth samples never scored: no filter output took their frame within
    /// [`MAX_PAIRING_DELAY_S`] (e.g. the measurement was rejected), or the waiting queue overflowed.
    pub unpaired_truth: usize,
    /// Truth samples never scored because the platform's motion at the truth or output stamp was not
    /// known from TF (platform TF seen, but not near that time).
    pub unpaired_no_platform: usize,
    /// The run so far.
    pub report: RunReport,
    last_clearance: Option<ClearanceRecord>,
    /// The platform's TF, for the carry-back in odom (module documentation).
    platform: PlatformTransforms,
}

impl Monitor {
    /// A monitor for `scenario`, with pose_kalman's default frames (`odom`, `scanner_optical_frame`).
    pub fn new(scenario: &str) -> Monitor {
        let p = pose_kalman::Params::default();
        Monitor::with_frames(scenario, &p.platform_frame, &p.reference_frame)
    }

    /// A monitor for `scenario` whose filter stabilises with TF from `platform_frame` (odom) to
    /// `reference_frame` (the scanner optical frame), as pose_kalman's parameters of those names.
    pub fn with_frames(scenario: &str, platform_frame: &str, reference_frame: &str) -> Monitor {
        // Ten seconds of history: a truth sample waits at most MAX_PAIRING_DELAY_S; the extrapolation
        // limit is pose_kalman's default (an output past it was not published by the filter either).
        let extrapolation_s = pose_kalman::Params::default().attitude_max_extrapolation_s;
        Monitor {
            start_s: None,
            estimates: VecDeque::new(),
            docking: VecDeque::new(),
            pending_truth: VecDeque::new(),
            unpaired_truth: 0,
            unpaired_no_platform: 0,
            report: RunReport {
                scenario: scenario.to_string(),
                ..Default::default()
            },
            last_clearance: None,
            platform: PlatformTransforms::new(
                platform_frame,
                reference_frame,
                10.0,
                extrapolation_s,
            ),
        }
    }

    /// A `/tf` (`is_static` false) or `/tf_static` message: the platform's transforms are kept for the
    /// carry-back, the others ignored.
    ///
    /// # Errors
    /// One line per transform refused (non-finite, zero quaternion, older than the newest held),
    /// naming the frames and the reason; the other transforms of the message are still taken.
    pub fn on_tf(&mut self, m: &TFMessage, is_static: bool) -> Result<(), String> {
        let mut problems = Vec::new();
        for t in &m.transforms {
            let (parent, child) = (&t.header.frame_id, &t.child_frame_id);
            let Some(iso) = t.transform.to_isometry() else {
                problems.push(format!(
                    "TF {parent} -> {child}: non-finite or zero-quaternion transform"
                ));
                continue;
            };
            let r = if is_static {
                self.platform.add_static(parent, child, iso).map(|_| ())
            } else {
                let stamp_s = t.header.stamp.as_secs_f64();
                self.platform
                    .add_dynamic(stamp_s, parent, child, iso)
                    .map(|_| ())
            };
            if let Err(e) = r {
                problems.push(format!("TF {parent} -> {child}: {e}"));
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems.join("; "))
        }
    }

    /// The output `est` of stamp `te` carried back to `t` (module documentation): in odom when the
    /// platform's TF is known, else (no platform TF at all: an unstabilised filter) in the scanner frame.
    ///
    /// # Errors
    /// The platform's TF has been seen but does not cover `te` or `t`.
    fn carry_back(
        &self,
        est: &RelativeState,
        te: f64,
        t: f64,
    ) -> Result<RelativeState, AttitudeUnavailable> {
        if self.platform.newest_s().is_none() {
            return Ok(propagate(est, t - te));
        }
        let at_output = self.platform.motion_at(te)?;
        let at_truth = self.platform.motion_at(t)?;
        let o = propagate_odom(&to_odom(est, &at_output), t - te);
        Ok(from_odom(&o, &at_truth))
    }

    fn rel_t(&mut self, stamp_s: f64) -> f64 {
        stamp_s - *self.start_s.get_or_insert(stamp_s)
    }

    /// A filter output. Returns the number of truth samples paired.
    pub fn on_estimate(&mut self, o: &Odometry) -> usize {
        if let Some(s) = state_from_odometry(o) {
            self.estimates
                .push_back((o.header.stamp.as_secs_f64(), s, o.pose.covariance));
            while self.estimates.len() > 500 {
                self.estimates.pop_front();
            }
        }
        self.pair_pending()
    }

    /// A docking-state output (last measurement time, status and 1σ of the output of its stamp).
    /// Returns the number of truth samples paired.
    pub fn on_docking_state(&mut self, d: &DockingState) -> usize {
        self.docking.push_back(d.clone());
        while self.docking.len() > 500 {
            self.docking.pop_front();
        }
        self.pair_pending()
    }

    /// A truth sample: waits for the filter output that has taken its frame (module
    /// documentation), then its errors are recorded. Returns the newest record when this call made
    /// one.
    pub fn on_truth(&mut self, truth: &Odometry) -> Option<&EstimateRecord> {
        let t = truth.header.stamp.as_secs_f64();
        let ts = state_from_odometry(truth)?;
        self.pending_truth.push_back((t, ts));
        while self.pending_truth.len() > 100 {
            self.pending_truth.pop_front();
            self.unpaired_truth += 1;
        }
        if self.pair_pending() > 0 {
            self.report.estimates.last()
        } else {
            None
        }
    }

    /// The docking state published with the output of stamp `te`.
    fn docking_at(&self, te: f64) -> Option<&DockingState> {
        self.docking
            .iter()
            .rev()
            .find(|d| (d.header.stamp.as_secs_f64() - te).abs() < 1e-6)
    }

    /// Pairs the waiting truth samples whose frame the filter has taken; drops those left unpaired
    /// for longer than [`MAX_PAIRING_DELAY_S`] of filter outputs. Returns the number paired.
    fn pair_pending(&mut self) -> usize {
        let mut paired = 0;
        let mut keep = VecDeque::new();
        while let Some((t, ts)) = self.pending_truth.pop_front() {
            let found = self.estimates.iter().find(|(te, _, _)| {
                *te >= t - 1e-6
                    && *te - t <= MAX_PAIRING_DELAY_S
                    && self.docking_at(*te).is_some_and(|d| {
                        d.valid
                            && (d.header.stamp.as_secs_f64() - d.time_since_measurement_s)
                                >= t - 1e-6
                    })
            });
            match found.copied() {
                Some((te, est, cov)) => match self.carry_back(&est, te, t) {
                    Ok(est) => {
                        let d = self.docking_at(te).cloned().unwrap_or_default();
                        self.record(t, &ts, &est, &cov, &d);
                        paired += 1;
                    }
                    Err(_) => self.unpaired_no_platform += 1,
                },
                None => {
                    let newest = self.estimates.back().map_or(f64::NEG_INFINITY, |e| e.0);
                    if newest - t <= MAX_PAIRING_DELAY_S {
                        keep.push_back((t, ts));
                    } else {
                        self.unpaired_truth += 1;
                    }
                }
            }
        }
        self.pending_truth = keep;
        paired
    }

    /// Records the estimate `est` carried back to the truth stamp `t`.
    fn record(
        &mut self,
        t: f64,
        ts: &RelativeState,
        est: &RelativeState,
        cov: &[f64; 36],
        d: &DockingState,
    ) {
        let (range, e) = errors(est, ts);
        let rate_sigma = (d.attitude_rate_sigma_radps.x.powi(2)
            + d.attitude_rate_sigma_radps.y.powi(2)
            + d.attitude_rate_sigma_radps.z.powi(2))
        .sqrt();
        let sig = [
            d.range_sigma_m,
            d.range_rate_sigma_mps,
            d.azimuth_sigma_rad,
            d.elevation_sigma_rad,
            d.azimuth_rate_sigma_radps,
            d.elevation_rate_sigma_radps,
            cov[21].max(0.0).sqrt(),
            cov[28].max(0.0).sqrt(),
            cov[35].max(0.0).sqrt(),
            rate_sigma,
        ];
        let t_rel = self.rel_t(t);
        self.report.estimates.push(EstimateRecord {
            t_s: t_rel,
            true_range_m: range,
            status: if d.status.is_empty() {
                "unknown".into()
            } else {
                d.status.clone()
            },
            errors: e,
            sigmas: sig,
            estimate: table_values(est),
            truth: table_values(ts),
        });
    }

    /// An obstacle report: the clearance to range-derived occupancy (the links' distances to
    /// occupied, or unknown-treated-as-occupied, space; self-collision distances are not obstacle
    /// clearance and are left out).
    pub fn on_obstacles(&mut self, r: &ObstacleReport) {
        let t = self.rel_t(r.header.stamp.as_secs_f64());
        let closest = r
            .links
            .iter()
            .filter(|l| !l.self_collision)
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        let c = ClearanceRecord {
            t_s: t,
            min_clearance_m: closest.map(|l| l.distance_m).unwrap_or(f64::INFINITY),
            closest_link: closest.map(|l| l.link_name.clone()).unwrap_or_default(),
            stop: r.stop,
        };
        self.last_clearance = Some(c.clone());
        self.report.clearance.push(c);
    }

    /// One progress line.
    pub fn progress_line(&self) -> String {
        let Some(e) = self.report.estimates.last() else {
            return "waiting for the first filtered pose...".into();
        };
        let att = (e.errors[6].powi(2) + e.errors[7].powi(2) + e.errors[8].powi(2))
            .sqrt()
            .to_degrees();
        let clear = match &self.last_clearance {
            Some(c) if c.min_clearance_m.is_finite() => format!(
                "{:.2} m ({}){}",
                c.min_clearance_m,
                c.closest_link,
                if c.stop { " STOP" } else { "" }
            ),
            Some(_) => "clear".into(),
            None => "n/a".into(),
        };
        format!(
            "t={:6.1}s [{}] range {:8.3} m (err {:+.4}) | closing {:+7.3} m/s (err {:+.4}) | attitude err {:.3} deg | clearance {}",
            e.t_s, e.status, e.estimate[0], e.errors[0], -e.estimate[1], e.errors[1], att, clear
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use fts_msgs::builtin_interfaces::Time;
    use fts_msgs::geometry_msgs::Pose;

    fn odom(t: f64, x: f64, vz: f64) -> Odometry {
        let mut o = Odometry::default();
        o.header.stamp = Time::from_secs_f64(t);
        o.pose.pose = Pose::from(nalgebra::Isometry3::translation(x, 0.0, 20.0));
        o.twist.twist.linear.z = vz;
        o
    }

    fn docking(t: f64, meas_s: f64) -> DockingState {
        let mut d = DockingState::default();
        d.header.stamp = Time::from_secs_f64(t);
        d.valid = true;
        d.time_since_measurement_s = t - meas_s;
        d
    }

    #[test]
    fn truth_waits_for_the_output_that_took_its_frame() {
        let mut m = Monitor::new("test");
        // Truth at 10.00 (z = 20, closing at 1 m/s).
        assert!(m.on_truth(&odom(10.0, 0.0, -1.0)).is_none());
        // An output stamped at the truth stamp, predicted from the previous frame (9.90) with a stale
        // velocity: not the filtered state of this frame.
        assert_eq!(m.on_docking_state(&docking(10.0, 9.9)), 0);
        assert_eq!(m.on_estimate(&odom(10.0, 0.0, -1.1)), 0);
        // The output after the frame of 10.00 was taken, 70 ms later: carried back to 10.00.
        assert_eq!(m.on_docking_state(&docking(10.07, 10.0)), 0);
        let mut o = odom(10.07, 0.0, -1.0);
        o.pose.pose.position.z = 20.0 - 0.07;
        assert_eq!(m.on_estimate(&o), 1);
        let r = m.report.estimates.last().unwrap();
        assert!(r.errors[0].abs() < 1e-9, "range error {}", r.errors[0]);
        assert!(r.errors[1].abs() < 1e-9, "range rate error {}", r.errors[1]);
        assert!(m.progress_line().contains("range"));
    }

    #[test]
    fn no_pairing_without_an_output_that_took_the_frame() {
        let mut m = Monitor::new("test");
        m.on_truth(&odom(10.0, 0.0, 0.0));
        m.on_docking_state(&docking(10.05, 9.9));
        m.on_estimate(&odom(10.05, 0.0, 0.0));
        // Outputs go on without the frame of 10.00 (its measurement rejected): dropped, not paired.
        m.on_docking_state(&docking(11.0, 9.9));
        m.on_estimate(&odom(11.0, 0.0, 0.0));
        assert!(m.report.estimates.is_empty());
        assert!(m.pending_truth.is_empty());
        assert_eq!(m.unpaired_truth, 1);
    }

    /// Law: for a braking approach (the docking demo's glideslope, range 3.55 + 96.45 e^(-t/30) m) and
    /// a filter whose state at each frame stamp is exact, published over DDS as the pose_kalman node
    /// does (50 Hz ticks predicting from the last frame at constant velocity, and an output right
    /// after each frame is taken, 15 ms after its scan ended), the monitor's range and range-rate
    /// errors are zero, as in-process, whatever the order of arrival of truth and outputs. Pairing with
    /// the output nearest the truth stamp took the tick predicted from the previous frame, a range
    /// rate lagging by one frame of braking (~0.33 % of the closing rate).
    #[test]
    fn braking_approach_range_rate_is_the_closed_form() {
        let (tau, r0, r1) = (30.0, 96.45, 3.55);
        let range = |t: f64| r1 + r0 * (-t / tau).exp();
        let rate = |t: f64| -r0 / tau * (-t / tau).exp();
        let (period, half_scan, latency) = (0.1, 0.05, 0.015);
        // (arrival time, event): 0 truth, 1 output (stamp, meas stamp).
        let mut events: Vec<(f64, u8, f64, f64)> = Vec::new();
        for k in 0..200 {
            let tk = k as f64 * period + half_scan;
            events.push((tk + half_scan, 0, tk, tk));
            let te = tk + half_scan + latency;
            events.push((te, 1, te, tk));
        }
        for j in 1..1000 {
            let te = j as f64 * 0.02;
            let Some(tk) = (0..200)
                .map(|k| k as f64 * period + half_scan)
                .rev()
                .find(|tk| tk + half_scan + latency <= te)
            else {
                continue;
            };
            events.push((te, 1, te, tk));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut m = Monitor::new("test");
        for (_, kind, stamp, meas) in events {
            if kind == 0 {
                let mut o = odom(stamp, 0.0, rate(stamp));
                o.pose.pose.position.z = range(stamp);
                m.on_truth(&o);
            } else {
                // Constant-velocity prediction from the exact state at the last frame taken.
                let mut o = odom(stamp, 0.0, rate(meas));
                o.pose.pose.position.z = range(meas) + rate(meas) * (stamp - meas);
                m.on_docking_state(&docking(stamp, meas));
                m.on_estimate(&o);
            }
        }
        assert!(
            m.report.estimates.len() >= 198,
            "{}",
            m.report.estimates.len()
        );
        for r in &m.report.estimates {
            assert!(
                r.errors[0].abs() < 1e-9,
                "range error {} at {}",
                r.errors[0],
                r.t_s
            );
            assert!(
                r.errors[1].abs() < 1e-9,
                "range rate error {} at {}",
                r.errors[1],
                r.t_s
            );
        }
    }

    /// Law: a target at constant velocity and constant body rate in odom, seen from a scanner whose
    /// platform rotates with angular acceleration (rotation vector quadratic in time about a fixed
    /// axis, which the filter's three-sample TF interpolation reproduces exactly, behind a static
    /// mount with a lever arm), and a filter whose state is exact at every frame (its odom prediction
    /// is then exact too): the carried-back bearing rates, range rate and attitude rate have zero
    /// error. The truth's rates are central differences of the closed-form scanner-frame pose
    /// (h = 1e-4 s: truncation ~|d³p/dt³| h²/6 < 1e-12 m/s, rounding ~1e-16 · 20 m / h = 2e-11 m/s, so
    /// bearing rates to ~1e-12 rad/s; tolerance 1e-9 rad/s against Table 1's 5.2e-5). A straight line
    /// in the scanner frame keeps the platform rate of the output stamp, off by the platform's angular
    /// acceleration (2e-3 rad/s²) times the 70 ms carried over: above 1e-4 rad/s, which the test also
    /// checks so that it can tell the two apart.
    #[test]
    fn rotating_scanner_constant_velocity_target_carries_back_exactly() {
        use fts_msgs::geometry_msgs::{Transform, TransformStamped};
        use fts_msgs::std_msgs::Header;
        use nalgebra::{Isometry3, Translation3};
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        // Platform rotation angle [rad]: 2e-3 rad/s and 2e-3 rad/s² about `axis`.
        let angle = |t: f64| 2e-3 * t + 1e-3 * t * t;
        let odom_from_base = |t: f64| {
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_scaled_axis(axis * angle(t)),
            )
        };
        let frames = scanner_driver::params::FrameParams::default();
        let statics = scanner_driver::messages::static_transforms(
            Time::from_secs_f64(0.0),
            &frames,
            [0.4, -0.2, 1.1],
            [0.02, -0.01, 0.03],
        );
        let mut base_from_optical = Isometry3::identity();
        for t in &statics.transforms {
            base_from_optical *= t.transform.to_isometry().unwrap();
        }
        let odom_from_optical = |t: f64| odom_from_base(t) * base_from_optical;
        // Target in odom: constant velocity, constant body rate.
        let (p0, v0) = (
            Vector3::new(3.0, -2.0, 18.0),
            Vector3::new(-0.05, 0.02, -0.3),
        );
        let (q0, w_i) = (
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
            Vector3::new(0.02, -0.05, 0.03),
        );
        let pose = |t: f64| {
            let inv = odom_from_optical(t).inverse();
            let p = inv * nalgebra::Point3::from(p0 + v0 * t);
            let q = inv.rotation * q0 * UnitQuaternion::from_scaled_axis(w_i * t);
            (p.coords, q)
        };
        // The scanner-frame state by central differences of the closed form.
        let state = |t: f64| {
            let h = 1e-4;
            let ((p, q), (pa, qa), (pb, qb)) = (pose(t), pose(t - h), pose(t + h));
            RelativeState {
                position_m: p,
                velocity_mps: (pb - pa) / (2.0 * h),
                attitude: q,
                body_rate_radps: (qa.inverse() * qb).scaled_axis() / (2.0 * h),
            }
        };
        let msg = |t: f64, s: &RelativeState| {
            let mut o = Odometry::default();
            o.header.stamp = Time::from_secs_f64(t);
            o.pose.pose = Pose::from(Isometry3::from_parts(s.position_m.into(), s.attitude));
            o.twist.twist.linear = (s.attitude.inverse() * s.velocity_mps).into();
            o.twist.twist.angular = s.body_rate_radps.into();
            o
        };
        let mut m = Monitor::new("test");
        let mut straight_line_bearing_rate_err: f64 = 0.0;
        m.on_tf(&statics, true).unwrap();
        let tf_at = |t: f64| TFMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: Time::from_secs_f64(t),
                    frame_id: frames.odom.clone(),
                },
                child_frame_id: frames.base_link.clone(),
                transform: Transform::from(odom_from_base(t)),
            }],
        };
        let (period, half_scan, latency) = (0.1, 0.05, 0.02);
        // Three frames' TF before the first scored one (the interpolation needs three samples to
        // carry an angular acceleration).
        for k in 0..3 {
            m.on_tf(&tf_at(0.7 + k as f64 * period), false).unwrap();
        }
        for k in 0..60 {
            let tk = 1.0 + k as f64 * period;
            // Published at the end of the scan: TF odom -> base_link of the frame, then its truth.
            m.on_tf(&tf_at(tk), false).unwrap();
            let truth = state(tk);
            m.on_truth(&msg(tk, &truth));
            // The output after the frame is taken, 70 ms after its mid-scan stamp.
            let te = tk + half_scan + latency;
            let out = state(te);
            m.on_docking_state(&docking(te, tk));
            assert_eq!(m.on_estimate(&msg(te, &out)), 1, "frame {k}");
            let old = crate::table1::bearing_values(&propagate(&out, tk - te));
            let exact = crate::table1::bearing_values(&truth);
            straight_line_bearing_rate_err = straight_line_bearing_rate_err
                .max((old[4] - exact[4]).abs())
                .max((old[5] - exact[5]).abs());
        }
        assert_eq!(m.report.estimates.len(), 60);
        assert_eq!(m.unpaired_no_platform, 0);
        for r in &m.report.estimates {
            for (i, tol) in [
                (0, 1e-9),
                (1, 1e-9),
                (2, 1e-10),
                (3, 1e-10),
                (4, 1e-9),
                (5, 1e-9),
                (9, 1e-9),
            ] {
                assert!(
                    r.errors[i].abs() < tol,
                    "error {i} = {:e} at {} s",
                    r.errors[i],
                    r.t_s
                );
            }
        }
        assert!(
            straight_line_bearing_rate_err > 1e-4,
            "straight-line bearing-rate error {straight_line_bearing_rate_err:e} rad/s"
        );
    }

    /// Platform TF seen but not covering the truth stamp (it stopped 2 s earlier, beyond the
    /// extrapolation limit): the sample is counted as not scored, not compared with a wrong frame.
    #[test]
    fn output_without_platform_motion_is_counted_not_scored() {
        use fts_msgs::geometry_msgs::{Transform, TransformStamped};
        use fts_msgs::std_msgs::Header;
        let mut m = Monitor::new("test");
        let frames = scanner_driver::params::FrameParams::default();
        m.on_tf(
            &scanner_driver::messages::static_transforms(
                Time::from_secs_f64(0.0),
                &frames,
                [0.0; 3],
                [0.0; 3],
            ),
            true,
        )
        .unwrap();
        let tf = TFMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: Time::from_secs_f64(8.0),
                    frame_id: frames.odom.clone(),
                },
                child_frame_id: frames.base_link.clone(),
                transform: Transform::from(nalgebra::Isometry3::identity()),
            }],
        };
        m.on_tf(&tf, false).unwrap();
        m.on_truth(&odom(10.0, 0.0, 0.0));
        m.on_docking_state(&docking(10.05, 10.0));
        assert_eq!(m.on_estimate(&odom(10.05, 0.0, 0.0)), 0);
        assert!(m.report.estimates.is_empty());
        assert_eq!(m.unpaired_no_platform, 1);
        // A non-finite transform is refused with its frames named.
        let mut bad = tf.clone();
        bad.transforms[0].transform.translation.x = f64::NAN;
        let e = m.on_tf(&bad, false).unwrap_err();
        assert!(e.contains("odom -> base_link"), "{e}");
    }
}
