//! `tf2_msgs`: the `/tf` and `/tf_static` message.

use crate::geometry_msgs::TransformStamped;
use serde::{Deserialize, Serialize};

/// [tf2_msgs/TFMessage](https://github.com/ros2/geometry2/blob/rolling/tf2_msgs/msg/TFMessage.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

crate::ros_message!("tf2_msgs", TFMessage);
