//! The demo monitor's logic, apart from ROS: pairs filter outputs with simulation truth,
//! accumulates the report and formats the progress line.
//!
//! Truth (`/fts/sim/target_truth`, one per frame at its mid-scan stamp) is compared with the filtered
//! state *after* the filter has taken that frame's measurement, as in-process (`pipeline.rs`: the
//! filtered state at the frame stamp): the truth waits for the first filter output
//! (`/fts/target/odometry`) whose docking state of the same stamp (`/fts/target/docking_state`) reports
//! a last measurement at or after the truth stamp (`stamp - time_since_measurement_s`), and that
//! estimate is carried back to the truth stamp with its own velocity and body rate (the filter's
//! constant-velocity prediction, so the comparison is at one instant). The 50 Hz outputs stamped near
//! the truth stamp but published before the frame reached the filter are predictions from the previous
//! frame: paired with them, a braking approach's range rate lagged by one frame of deceleration.

use crate::report::{ClearanceRecord, EstimateRecord, RunReport};
use crate::table1::{RelativeState, errors};
use fts_msgs::msg::{DockingState, ObstacleReport};
use fts_msgs::nav_msgs::Odometry;
use nalgebra::{UnitQuaternion, Vector3};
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

fn propagate(s: &RelativeState, dt: f64) -> RelativeState {
    RelativeState {
        position_m: s.position_m + s.velocity_mps * dt,
        attitude: s.attitude * UnitQuaternion::from_scaled_axis(s.body_rate_radps * dt),
        ..*s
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
#[derive(Default)]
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
    /// The run so far.
    pub report: RunReport,
    last_clearance: Option<ClearanceRecord>,
}

impl Monitor {
    /// A monitor for `scenario`.
    pub fn new(scenario: &str) -> Monitor {
        Monitor {
            report: RunReport {
                scenario: scenario.to_string(),
                ..Default::default()
            },
            ..Default::default()
        }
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
                Some((te, est, cov)) => {
                    let d = self.docking_at(te).cloned().unwrap_or_default();
                    self.record(t, &ts, te, &est, &cov, &d);
                    paired += 1;
                }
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

    fn record(
        &mut self,
        t: f64,
        ts: &RelativeState,
        te: f64,
        est: &RelativeState,
        cov: &[f64; 36],
        d: &DockingState,
    ) {
        let est = propagate(est, t - te);
        let (range, e) = errors(&est, ts);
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
            estimate: table_values(&est),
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
}
