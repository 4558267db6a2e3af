//! Conversions between the ROS messages of `fts_msgs` and the library types (lands with fts_msgs).
