//! pose_kalman: relative pose and motion filter of the target, with the paper's Table 1 outputs.
//!
//! ERIM 1988, section 2: pose measurements from the model matcher (direction-cosine matrix and position)
//! are fed "into a Kalman filter. This provides for continuous prediction of spacecraft motion and
//! estimation of probable errors in location", riding through missing measurements.
//!
//! * [`params`] — the typed parameters (also the ROS parameters of the node).
//! * [`model`] — process models: constant velocity / Clohessy–Wiltshire translation, torque-free rotation.
//! * [`filter`] — the error-state (multiplicative) EKF with input checks, gating, symmetry handling,
//!   late-measurement re-filtering and re-initialisation.
//! * [`outputs`] — Table 1 quantities with 1σ and ROS-layout covariances.
//!
//! Time is `f64` seconds on any monotonic clock shared by the measurements and the queries (the node uses
//! header stamps). Pure and deterministic: no I/O, no middleware, no global state.
//!
//! Frames: pose measurements are in the reference frame (default `scanner_optical_frame`). When they carry
//! `odom_from_reference` (the platform's attitude and the scanner lever arm from TF) the state lives in the
//! platform-stabilised frame `odom` (non-rotating: the platform's roll, pitch and yaw are not target
//! motion) and the outputs are brought back into the reference frame at the output time
//! ([`PoseFilter::estimate_in_reference`], [`platform::PlatformTrack`]); otherwise the state lives in the
//! reference frame, taken as inertial. The attitude is `filter_frame_from_target`.

#![warn(missing_docs)]

pub mod filter;
pub mod model;
pub mod outputs;
pub mod params;
pub mod platform;
pub mod so3;

pub use filter::{Accepted, Counters, Pose, PoseFilter, PoseMeasurement, Rejection, StateBlock};
pub use model::{Cov12, Model, Nominal};
pub use outputs::{DockingQuantities, Estimate, Quantity, Status, TABLE1_LEN, table1_values};
pub use params::{Params, ProcessModel};
pub use platform::{
    AttitudeUnavailable, PlatformError, PlatformMotion, PlatformTrack, PlatformTransforms,
};

/// Errors of the pose_kalman library.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter is outside its allowed range.
    #[error("parameter {name} = {value} is out of range: allowed {allowed}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: String,
        /// The allowed range.
        allowed: &'static str,
    },
}
