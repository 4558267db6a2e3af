//! ROS 2 message types of fts_sensing as plain serde structs.
//!
//! Every struct mirrors its `.msg` definition field for field and in order, which is all the CDR
//! encoding of ROS 2 needs: ros2-client serialises these structs with RustDDS's CDR serializer.
//!
//! - Standard ROS messages are written by hand, one module per ROS package, each struct linking
//!   the `.msg` it mirrors. Golden-byte tests (`msgs/tests/golden_cdr.rs`) decode bytes produced
//!   by rclpy's `serialize_message` and compare values.
//! - The suite's own messages ([`msg`]) are generated at build time from the interface package
//!   `msgs/fts_msgs/msg/*.msg` (the same files `colcon build` turns into rclpy types), so the Rust
//!   and ROS definitions cannot drift apart.
//!
//! [`RosMessage`] gives each type its ROS package and name, which the node runtime turns into
//! the DDS type name (`pkg::msg::dds_::Name_`).

#![warn(missing_docs)]

pub mod builtin_interfaces;
pub mod convert;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod image;
pub mod nav_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod trajectory_msgs;
pub mod visualization_msgs;

mod serde_array;

/// The suite's own messages, generated from `msgs/fts_msgs/msg/*.msg`.
#[allow(missing_docs, clippy::all)]
pub mod msg {
    include!(concat!(env!("OUT_DIR"), "/fts_msgs_generated.rs"));
}

/// A ROS 2 message type: a serde struct in `.msg` field order plus its ROS package and name.
pub trait RosMessage:
    serde::Serialize + serde::de::DeserializeOwned + Clone + std::fmt::Debug + Send + Sync + 'static
{
    /// ROS package, e.g. `"sensor_msgs"`.
    const PACKAGE: &'static str;
    /// Message name within the package, e.g. `"Image"`.
    const NAME: &'static str;

    /// The ROS type name as `ros2 topic info` prints it, e.g. `sensor_msgs/msg/Image`.
    fn ros_type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

/// Implements [`RosMessage`] for hand-written standard types.
macro_rules! ros_message {
    ($pkg:literal, $($ty:ident),+ $(,)?) => {
        $(impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = stringify!($ty);
        })+
    };
}
pub(crate) use ros_message;
