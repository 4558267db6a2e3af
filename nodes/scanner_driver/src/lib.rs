//! scanner_driver: the simulated AMCW laser range scanner of fts_sensing (section 3 of the ERIM 1988
//! paper) as a pure library, plus the conversion of its frames to ROS messages. The ROS node
//! (`src/main.rs`) is a thin binary around [`backend::ScannerBackend`].
//!
//! * [`amcw`]: phase ranging, ambiguity intervals, two-frequency unwrapping, modulation table, S/N model.
//! * [`motion`]: target translation (linear, glideslope, Clohessy–Wiltshire), tumble, platform attitude.
//! * [`scenario`]: scenario files `config/scenarios/*.yaml` with the object models of `config/models/`.
//! * [`raster`]: the two-mirror raster: angles and per-pixel times.
//! * [`pacing`]: which frame is due when, on the wall clock or `/clock`.
//! * [`sim`]: ray casting and the measurement model; [`sim::Frame`] is one frame.
//! * [`messages`]: `Frame` → sensor_msgs / nav_msgs / fts_msgs messages.
//! * [`params`]: every parameter with its default and validation.
#![warn(missing_docs)]

pub mod amcw;
pub mod backend;
mod error;
pub mod messages;
pub mod motion;
pub mod pacing;
pub mod params;
pub mod raster;
pub mod scenario;
pub mod sim;

pub use error::ScannerError;
pub use params::ScannerParams;
pub use sim::{Frame, Simulator};
