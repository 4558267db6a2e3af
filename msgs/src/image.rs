//! Checked, typed access to `sensor_msgs/Image` data.
//!
//! Every node that receives an image goes through [`ImageView`] so that wrong encodings, sizes,
//! steps and byte orders are reported the same way everywhere.

use crate::sensor_msgs::Image;
use crate::std_msgs::Header;

/// Image encodings used by the suite (the `sensor_msgs/image_encodings` names).
pub mod encodings {
    /// One 32-bit float channel.
    pub const TYPE_32FC1: &str = "32FC1";
    /// One 16-bit unsigned channel.
    pub const TYPE_16UC1: &str = "16UC1";
    /// One 8-bit channel.
    pub const MONO8: &str = "mono8";
    /// Three 8-bit channels, red, green, blue.
    pub const RGB8: &str = "rgb8";
}

/// Why an image could not be read as the requested pixel type.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageError {
    /// The encoding is not the expected one.
    WrongEncoding {
        /// Expected encoding.
        expected: &'static str,
        /// Encoding found.
        found: String,
    },
    /// `step` is smaller than `width * bytes_per_pixel`.
    StepTooSmall {
        /// `step` in the message.
        step: u32,
        /// Minimum row length.
        min_step: usize,
    },
    /// `data` does not hold `step * height` bytes.
    WrongDataLength {
        /// Bytes expected.
        expected: usize,
        /// Bytes found.
        found: usize,
    },
    /// The image is not of the expected size.
    WrongSize {
        /// Expected (width, height).
        expected: (u32, u32),
        /// Found (width, height).
        found: (u32, u32),
    },
}

impl std::fmt::Display for ImageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImageError::WrongEncoding { expected, found } => {
                write!(f, "image encoding is '{found}', expected '{expected}'")
            }
            ImageError::StepTooSmall { step, min_step } => {
                write!(
                    f,
                    "image step {step} is smaller than width × pixel size = {min_step}"
                )
            }
            ImageError::WrongDataLength { expected, found } => {
                write!(
                    f,
                    "image data holds {found} bytes, step × height = {expected}"
                )
            }
            ImageError::WrongSize { expected, found } => write!(
                f,
                "image is {}×{}, expected {}×{}",
                found.0, found.1, expected.0, expected.1
            ),
        }
    }
}

impl std::error::Error for ImageError {}

/// A pixel type that images carry.
pub trait Pixel: Copy + Default {
    /// The `sensor_msgs` encoding of a one-channel image of this type.
    const ENCODING: &'static str;
    /// Bytes per pixel.
    const SIZE: usize;
    /// Decode one pixel.
    fn read(bytes: &[u8], big_endian: bool) -> Self;
    /// Encode one pixel, little endian, into `out` (`SIZE` bytes).
    fn write_le(self, out: &mut [u8]);
}

impl Pixel for f32 {
    const ENCODING: &'static str = encodings::TYPE_32FC1;
    const SIZE: usize = 4;
    fn read(b: &[u8], big_endian: bool) -> f32 {
        let a = [b[0], b[1], b[2], b[3]];
        if big_endian {
            f32::from_be_bytes(a)
        } else {
            f32::from_le_bytes(a)
        }
    }
    fn write_le(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
}

impl Pixel for u16 {
    const ENCODING: &'static str = encodings::TYPE_16UC1;
    const SIZE: usize = 2;
    fn read(b: &[u8], big_endian: bool) -> u16 {
        let a = [b[0], b[1]];
        if big_endian {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        }
    }
    fn write_le(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
}

impl Pixel for u8 {
    const ENCODING: &'static str = encodings::MONO8;
    const SIZE: usize = 1;
    fn read(b: &[u8], _big_endian: bool) -> u8 {
        b[0]
    }
    fn write_le(self, out: &mut [u8]) {
        out[0] = self;
    }
}

/// Builds a one-channel little-endian image from row-major pixels (`width * height` of them).
///
/// # Panics
/// Never: a `pixels` slice of the wrong length is padded with zeros or truncated, and that is a
/// programming error caught by the debug assertion.
pub fn image_from_pixels<P: Pixel>(header: Header, width: u32, height: u32, pixels: &[P]) -> Image {
    let n = width as usize * height as usize;
    debug_assert_eq!(pixels.len(), n, "pixel count must be width × height");
    // Presized and written in place (no capacity check per pixel); pixels beyond `pixels` stay
    // zero, pixels beyond `n` are not written.
    let mut data = vec![0u8; n * P::SIZE];
    for (out, &p) in data.chunks_exact_mut(P::SIZE).zip(pixels) {
        p.write_le(out);
    }
    Image {
        header,
        height,
        width,
        encoding: P::ENCODING.to_string(),
        is_bigendian: 0,
        step: width * P::SIZE as u32,
        data,
    }
}

/// Reads a one-channel image into row-major pixels after checking encoding, step and length.
pub fn pixels_from_image<P: Pixel>(image: &Image) -> Result<Vec<P>, ImageError> {
    if image.encoding != P::ENCODING {
        return Err(ImageError::WrongEncoding {
            expected: P::ENCODING,
            found: image.encoding.clone(),
        });
    }
    let (w, h) = (image.width as usize, image.height as usize);
    let min_step = w * P::SIZE;
    let step = image.step as usize;
    if step < min_step {
        return Err(ImageError::StepTooSmall {
            step: image.step,
            min_step,
        });
    }
    if image.data.len() != step * h {
        return Err(ImageError::WrongDataLength {
            expected: step * h,
            found: image.data.len(),
        });
    }
    let big = image.is_bigendian != 0;
    let mut out = Vec::with_capacity(w * h);
    for row in image.data.chunks_exact(step.max(1)).take(h) {
        for px in row[..min_step].chunks_exact(P::SIZE) {
            out.push(P::read(px, big));
        }
    }
    Ok(out)
}

/// Like [`pixels_from_image`], also checking the size.
pub fn pixels_of_size<P: Pixel>(
    image: &Image,
    width: u32,
    height: u32,
) -> Result<Vec<P>, ImageError> {
    if (image.width, image.height) != (width, height) {
        return Err(ImageError::WrongSize {
            expected: (width, height),
            found: (image.width, image.height),
        });
    }
    pixels_from_image(image)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_f32_with_nan() {
        let px = [1.5f32, f32::NAN, -2.0, 0.0, 7.25, f32::INFINITY];
        let img = image_from_pixels(Header::default(), 3, 2, &px);
        assert_eq!(img.step, 12);
        let back: Vec<f32> = pixels_from_image(&img).expect("valid image");
        for (a, b) in px.iter().zip(&back) {
            assert!(a.to_bits() == b.to_bits());
        }
    }

    #[test]
    fn padded_rows_and_big_endian_are_read() {
        let mut img = Image {
            width: 2,
            height: 2,
            encoding: "16UC1".into(),
            is_bigendian: 1,
            step: 6,
            ..Default::default()
        };
        img.data = vec![0, 1, 0, 2, 9, 9, 1, 0, 2, 0, 9, 9];
        let px: Vec<u16> = pixels_from_image(&img).expect("valid");
        assert_eq!(px, vec![1, 2, 256, 512]);
    }

    #[test]
    fn errors_name_the_problem() {
        let img = image_from_pixels(Header::default(), 2, 2, &[0u16; 4]);
        let e = pixels_from_image::<f32>(&img).unwrap_err();
        assert_eq!(e.to_string(), "image encoding is '16UC1', expected '32FC1'");
        let mut short = image_from_pixels(Header::default(), 2, 2, &[0f32; 4]);
        short.data.pop();
        assert!(matches!(
            pixels_from_image::<f32>(&short),
            Err(ImageError::WrongDataLength {
                expected: 16,
                found: 15
            })
        ));
        short.step = 3;
        assert!(matches!(
            pixels_from_image::<f32>(&short),
            Err(ImageError::StepTooSmall { .. })
        ));
        let ok = image_from_pixels(Header::default(), 2, 2, &[0f32; 4]);
        assert!(matches!(
            pixels_of_size::<f32>(&ok, 3, 2),
            Err(ImageError::WrongSize { .. })
        ));
    }
}
