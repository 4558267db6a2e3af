//! `nav_msgs`: odometry.

use crate::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// [nav_msgs/Odometry](https://github.com/ros2/common_interfaces/blob/rolling/nav_msgs/msg/Odometry.msg):
/// pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and the pose's frame.
    pub header: Header,
    /// The twist's frame (the body).
    pub child_frame_id: String,
    /// Pose of the body in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// Velocity of the body, in `child_frame_id`.
    pub twist: TwistWithCovariance,
}

crate::ros_message!("nav_msgs", Odometry);
