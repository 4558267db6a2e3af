//! `rosgraph_msgs`: the `/clock` message for `use_sim_time`.

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// [rosgraph_msgs/Clock](https://github.com/ros2/rcl_interfaces/blob/rolling/rosgraph_msgs/msg/Clock.msg).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Current simulation time.
    pub clock: Time,
}

crate::ros_message!("rosgraph_msgs", Clock);
