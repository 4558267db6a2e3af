//! obstacle_avoidance (being written).
