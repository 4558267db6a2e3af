//! ROS 2 message types of fts_sensing (placeholder while the generator lands).
