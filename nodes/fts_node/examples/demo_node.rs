//! A minimal fts_sensing node: the pattern every node binary follows, and the placeholder the
//! rclpy harness uses to prove the runtime (`cargo run -p fts_node --example demo_node`).
//!
//! Publishes `geometry_msgs/PoseStamped` on `demo/pose` at `rate_hz` with the position from the
//! parameters; echoes every `PoseStamped` received on `demo/echo_in` to `demo/echo_out` with
//! `position.z` increased by one; counts received messages in `/diagnostics`.

use fts_msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
use fts_node::{NodeParams, Qos};
use serde::{Deserialize, Serialize};
use std::process::ExitCode;
use std::time::Duration;

/// Parameters of the demo node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct DemoParams {
    /// Publication rate [Hz], in (0, 1000]. Read-only.
    rate_hz: f64,
    /// Frame of the published pose.
    frame_id: String,
    /// Published position [m]; `position.x` can be changed at run time.
    position: PositionParams,
    /// Free-form tags, shown by `ros2 param get`.
    tags: Vec<String>,
}

/// A position [m].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct PositionParams {
    /// East [m]; can be changed at run time.
    x: f64,
    /// North [m].
    y: f64,
    /// Up [m].
    z: f64,
}

impl Default for PositionParams {
    fn default() -> Self {
        PositionParams {
            x: 1.0,
            y: -2.0,
            z: 3.5,
        }
    }
}

impl Default for DemoParams {
    fn default() -> Self {
        DemoParams {
            rate_hz: 10.0,
            frame_id: "scanner_optical_frame".into(),
            position: PositionParams::default(),
            tags: vec!["demo".into()],
        }
    }
}

impl NodeParams for DemoParams {
    fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(format!("rate_hz = {}: must be in (0, 1000]", self.rate_hz));
        }
        for (n, v) in [
            ("position.x", self.position.x),
            ("position.y", self.position.y),
            ("position.z", self.position.z),
        ] {
            if !v.is_finite() {
                return Err(format!("{n} = {v}: must be finite"));
            }
        }
        if self.frame_id.is_empty() {
            return Err("frame_id = '': must not be empty".into());
        }
        Ok(())
    }

    fn dynamic_parameters() -> &'static [&'static str] {
        &["position.x"]
    }
}

fn main() -> ExitCode {
    fts_node::main::<DemoParams, _, _>("demo_node", |mut node| async move {
        let pose_pub = node.publisher::<PoseStamped>("demo/pose", Qos::State)?;
        let echo_pub = node.publisher::<PoseStamped>("demo/echo_out", Qos::State)?;
        let echo_sub = node.subscription::<PoseStamped>("demo/echo_in", Qos::State)?;
        let diagnostics = node.diagnostics();
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / node.params().rate_hz));
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let p = node.params();
                    let msg = PoseStamped {
                        header: node.header(&p.frame_id),
                        pose: Pose {
                            position: Point { x: p.position.x, y: p.position.y, z: p.position.z },
                            orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
                        },
                    };
                    if let Err(e) = pose_pub.publish(msg) {
                        tracing::warn!("{e:#}");
                    }
                    diagnostics.tick("published");
                }
                mut m = echo_sub.recv() => {
                    diagnostics.count("received.echo_in");
                    m.pose.position.z += 1.0;
                    echo_pub.publish(m)?;
                }
            }
        }
    })
}
