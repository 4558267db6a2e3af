//! `trajectory_msgs`: joint trajectories.

use crate::builtin_interfaces::Duration;
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// [trajectory_msgs/JointTrajectoryPoint](https://github.com/ros2/common_interfaces/blob/rolling/trajectory_msgs/msg/JointTrajectoryPoint.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions, one per joint name.
    pub positions: Vec<f64>,
    /// Velocities (empty or one per joint).
    pub velocities: Vec<f64>,
    /// Accelerations (empty or one per joint).
    pub accelerations: Vec<f64>,
    /// Efforts (empty or one per joint).
    pub effort: Vec<f64>,
    /// Time of this point from the trajectory start.
    pub time_from_start: Duration,
}

/// [trajectory_msgs/JointTrajectory](https://github.com/ros2/common_interfaces/blob/rolling/trajectory_msgs/msg/JointTrajectory.msg).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp (start time) and frame.
    pub header: Header,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Points.
    pub points: Vec<JointTrajectoryPoint>,
}

crate::ros_message!("trajectory_msgs", JointTrajectoryPoint, JointTrajectory);
