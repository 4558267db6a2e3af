//! pose_kalman (being written).
