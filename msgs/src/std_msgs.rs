//! `std_msgs`: header, bool and colour.

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// [std_msgs/Header](https://github.com/ros2/common_interfaces/blob/rolling/std_msgs/msg/Header.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Coordinate frame of the data.
    pub frame_id: String,
}

impl Header {
    /// Header with the given stamp and frame.
    pub fn new(stamp: Time, frame_id: impl Into<String>) -> Header {
        Header {
            stamp,
            frame_id: frame_id.into(),
        }
    }
}

/// [std_msgs/Bool](https://github.com/ros2/common_interfaces/blob/rolling/std_msgs/msg/Bool.msg).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bool {
    /// The value.
    pub data: bool,
}

/// [std_msgs/ColorRGBA](https://github.com/ros2/common_interfaces/blob/rolling/std_msgs/msg/ColorRGBA.msg).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red, 0..1.
    pub r: f32,
    /// Green, 0..1.
    pub g: f32,
    /// Blue, 0..1.
    pub b: f32,
    /// Alpha (opacity), 0..1.
    pub a: f32,
}

crate::ros_message!("std_msgs", Header, Bool, ColorRGBA);
