//! The demo monitor's logic, apart from ROS: pairs filter outputs with simulation truth,
//! accumulates the report and formats the progress line.
//!
//! Truth (`/fts/sim/target_truth`, one per frame at its mid-scan stamp) is matched with the
//! filter output (`/fts/target/odometry`, 50 Hz) nearest in stamp; the estimate is carried to the
//! truth stamp with its own velocity and body rate (at most half an output period), so the
//! comparison is at one instant.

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

/// Accumulates a demo run.
#[derive(Default)]
pub struct Monitor {
    start_s: Option<f64>,
    estimates: VecDeque<(f64, RelativeState, [f64; 36])>,
    last_docking: Option<DockingState>,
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

    /// A filter output.
    pub fn on_estimate(&mut self, o: &Odometry) {
        if let Some(s) = state_from_odometry(o) {
            self.estimates
                .push_back((o.header.stamp.as_secs_f64(), s, o.pose.covariance));
            while self.estimates.len() > 500 {
                self.estimates.pop_front();
            }
        }
    }

    /// A docking-state output (for status and 1σ).
    pub fn on_docking_state(&mut self, d: &DockingState) {
        self.last_docking = Some(d.clone());
    }

    /// A truth sample: pairs it with the nearest estimate and records the errors. Returns the
    /// record when one was made.
    pub fn on_truth(&mut self, truth: &Odometry) -> Option<&EstimateRecord> {
        let t = truth.header.stamp.as_secs_f64();
        let ts = state_from_odometry(truth)?;
        let (te, est, cov) = *self
            .estimates
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))?;
        if (te - t).abs() > 0.05 {
            return None;
        }
        let est = propagate(&est, t - te);
        let (range, e) = errors(&est, &ts);
        let d = self.last_docking.clone().unwrap_or_default();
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
            truth: table_values(&ts),
        });
        self.report.estimates.last()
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

    #[test]
    fn estimates_are_carried_to_the_truth_stamp() {
        let mut m = Monitor::new("test");
        // Estimate at t=10.00 with vz = -1 m/s, truth at 10.01 where z = 19.99.
        m.on_estimate(&odom(10.0, 0.0, -1.0));
        let mut truth = odom(10.01, 0.0, -1.0);
        truth.pose.pose.position.z = 19.99;
        let r = m.on_truth(&truth).unwrap();
        assert!(r.errors[0].abs() < 1e-9, "range error {}", r.errors[0]);
        assert!(m.progress_line().contains("range"));
    }

    #[test]
    fn no_pairing_without_a_near_estimate() {
        let mut m = Monitor::new("test");
        m.on_estimate(&odom(10.0, 0.0, 0.0));
        assert!(m.on_truth(&odom(11.0, 0.0, 0.0)).is_none());
    }
}
