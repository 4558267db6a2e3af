//! The one error type of the segmentation library.

use thiserror::Error;

/// Everything that can go wrong turning range messages into a feature map.
///
/// Each variant names the offending input and what would make it acceptable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SegmentationError {
    /// An image has an encoding other than the one the topic contract requires.
    #[error("image `{image}` has encoding `{found}`, expected `{expected}`")]
    Encoding {
        /// Which image (`range`, `range_sigma`, `reflectance`, `labels`).
        image: &'static str,
        /// Encoding found in the message.
        found: String,
        /// Encoding required.
        expected: &'static str,
    },
    /// An image without pixels (a zero width or height).
    #[error("image `{image}` is {width}x{height}: it has no pixels")]
    Empty {
        /// Which image.
        image: &'static str,
        /// Width found [px].
        width: u32,
        /// Height found [px].
        height: u32,
    },
    /// Image sizes disagree with each other or with ScanInfo.
    #[error("image `{image}` is {width}x{height}, expected {expected_width}x{expected_height}")]
    Size {
        /// Which image.
        image: &'static str,
        /// Width found [px].
        width: u32,
        /// Height found [px].
        height: u32,
        /// Width expected [px].
        expected_width: u32,
        /// Height expected [px].
        expected_height: u32,
    },
    /// The row stride or data length of an image does not match its size and encoding.
    #[error("image `{image}`: {problem}")]
    Layout {
        /// Which image.
        image: &'static str,
        /// What is wrong (step, data length, endianness).
        problem: String,
    },
    /// The images and ScanInfo of one frame carry different stamps.
    #[error(
        "stamp of `{image}` ({found_sec}.{found_nanosec:09}) differs from range ({expected_sec}.{expected_nanosec:09})"
    )]
    StampMismatch {
        /// Which message.
        image: &'static str,
        /// Seconds found.
        found_sec: i32,
        /// Nanoseconds found.
        found_nanosec: u32,
        /// Seconds of the range image.
        expected_sec: i32,
        /// Nanoseconds of the range image.
        expected_nanosec: u32,
    },
    /// The images and ScanInfo of one frame name different frames.
    #[error("frame_id of `{image}` is '{found}', the range image's '{expected}'")]
    FrameIdMismatch {
        /// Which message.
        image: &'static str,
        /// Its frame_id.
        found: String,
        /// The range image's frame_id.
        expected: String,
    },
    /// A ScanInfo array has the wrong length.
    #[error("ScanInfo.{field} has {found} entries, expected {expected}")]
    ScanInfoLength {
        /// Field name.
        field: &'static str,
        /// Entries found.
        found: usize,
        /// Entries expected.
        expected: usize,
    },
    /// A ScanInfo value is not finite or not a unit quaternion.
    #[error("ScanInfo.{field}[{index}] is invalid: {problem}")]
    ScanInfoValue {
        /// Field name.
        field: &'static str,
        /// Index in the array.
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// The frame has no valid range pixel at all.
    #[error("frame has no valid range pixel (all NaN, non-positive or out of range)")]
    AllInvalid,
    /// A parameter is outside its allowed range.
    #[error("parameter `{name}` = {value} is out of range: {allowed}")]
    Parameter {
        /// Parameter name as in `config/segmentation.yaml`.
        name: &'static str,
        /// The offending value, printed.
        value: String,
        /// The allowed range.
        allowed: &'static str,
    },
}
