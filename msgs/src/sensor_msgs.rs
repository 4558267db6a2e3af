//! `sensor_msgs`: images, point clouds, joint states and IMU.

use crate::geometry_msgs::{Quaternion, Vector3};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// [sensor_msgs/Image](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/Image.msg).
/// See [`crate::image`] for checked typed access.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Stamp and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`32FC1`, `16UC1`, `mono8`, ...).
    pub encoding: String,
    /// 1 if the data is big endian.
    pub is_bigendian: u8,
    /// Row length in bytes.
    pub step: u32,
    /// Pixel data, `step * height` bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// [sensor_msgs/CompressedImage](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/CompressedImage.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// Compression format (`jpeg`, `png`).
    pub format: String,
    /// Compressed bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// [sensor_msgs/PointField](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/PointField.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    /// Field name (`x`, `y`, `z`, ...).
    pub name: String,
    /// Byte offset within a point.
    pub offset: u32,
    /// One of the datatype constants.
    pub datatype: u8,
    /// Number of elements.
    pub count: u32,
}

impl PointField {
    /// int8.
    pub const INT8: u8 = 1;
    /// uint8.
    pub const UINT8: u8 = 2;
    /// int16.
    pub const INT16: u8 = 3;
    /// uint16.
    pub const UINT16: u8 = 4;
    /// int32.
    pub const INT32: u8 = 5;
    /// uint32.
    pub const UINT32: u8 = 6;
    /// float32.
    pub const FLOAT32: u8 = 7;
    /// float64.
    pub const FLOAT64: u8 = 8;
}

/// [sensor_msgs/PointCloud2](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/PointCloud2.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2 {
    /// Stamp and frame.
    pub header: Header,
    /// Rows (1 for unordered clouds).
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// Layout of one point.
    pub fields: Vec<PointField>,
    /// Big-endian data.
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row.
    pub row_step: u32,
    /// Point data.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    /// True if there are no invalid points.
    pub is_dense: bool,
}

/// [sensor_msgs/JointState](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/JointState.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions [rad or m], empty or one per name.
    pub position: Vec<f64>,
    /// Velocities [rad/s or m/s], empty or one per name.
    pub velocity: Vec<f64>,
    /// Efforts [N·m or N], empty or one per name.
    pub effort: Vec<f64>,
}

/// [sensor_msgs/Imu](https://github.com/ros2/common_interfaces/blob/rolling/sensor_msgs/msg/Imu.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Stamp and frame.
    pub header: Header,
    /// Orientation of `header.frame_id` in the fixed frame.
    pub orientation: Quaternion,
    /// Row-major 3×3 covariance [rad²]; element 0 = -1 means no orientation.
    pub orientation_covariance: [f64; 9],
    /// Angular velocity [rad/s].
    pub angular_velocity: Vector3,
    /// Row-major 3×3 covariance.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration [m/s²].
    pub linear_acceleration: Vector3,
    /// Row-major 3×3 covariance.
    pub linear_acceleration_covariance: [f64; 9],
}

crate::ros_message!(
    "sensor_msgs",
    Image,
    CompressedImage,
    PointField,
    PointCloud2,
    JointState,
    Imu
);
