//! Shared ROS 2 plumbing of the fts_sensing nodes, on ros2-client (RustDDS).
//!
//! Nothing here is an algorithm: this crate makes each node's thin binary a real ROS 2 node that
//! stock tools (`ros2 node/topic/param`, rclpy, RViz) can see, configure and talk to.
//!
//! - [`args`]: the ROS command line (`--ros-args -r __node:= -r __ns:= -r from:=to -p name:=value
//!   --params-file FILE --log-level LEVEL`).
//! - [`params`]: a typed parameter struct per node ([`NodeParams`]) declared as ROS parameters,
//!   layered from defaults, params files and `-p`, validated, and updated at run time where the
//!   node allows it.
//! - [`qos`]: the SENSOR / STATE / LATCHED presets and `qos_overrides.*` parameters.
//! - [`diagnostics`]: counters, rates and problems published on `/diagnostics`.
//! - [`FtsNode`] and [`main`]: node creation with `ROS_DOMAIN_ID`, topic name resolution and
//!   remapping, publishers and subscriptions by message type, `/rosout` and tracing logs, and a
//!   clean shutdown on SIGINT/SIGTERM (DDS announces that the node leaves).
//!
//! # Example
//! A complete node is in `examples/demo_node.rs`:
//! ```ignore
//! fn main() -> std::process::ExitCode {
//!     fts_node::main::<DemoParams, _, _>("demo_node", |mut node| async move {
//!         let publisher = node.publisher::<PoseStamped>("demo/pose", Qos::State)?;
//!         let mut tick = tokio::time::interval(std::time::Duration::from_millis(100));
//!         loop {
//!             tick.tick().await;
//!             let p = node.params();
//!             publisher.publish(make_pose(&p, node.now()))?;
//!         }
//!     })
//! }
//! ```

#![warn(missing_docs)]

pub mod args;
pub mod diagnostics;
mod logging;
mod node;
mod param_service;
pub mod params;
pub mod qos;

pub use diagnostics::Diagnostics;
pub use node::{FtsNode, Publisher, Subscription, main, resolve_topic};
pub use params::NodeParams;
pub use qos::Qos;
pub use ros2_client;
