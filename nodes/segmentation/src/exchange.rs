//! Files for scoring another segmenter on the same frames as ours (`segmentation_eval
//! --export DIR` writes them, `--external DIR` scores the other program's labels with the same
//! Hoover metrics). Plain little-endian binary and text, so that any program can read and write
//! them without our message types:
//!
//! - points: `width * height` points, row-major, each three `f32` (x, y, z) in metres in the
//!   frame's reference frame (the back-projection of [`crate::frame::back_project`], rows
//!   corrected for the platform's attitude); `(0, 0, 0)` where the pixel has no return (a return
//!   never lies at the sensor's origin);
//! - labels: `width * height` `u16`, row-major, 0 = no region;
//! - normals: one line per planar region, `id nx ny nz` (blank lines and lines starting with `#`
//!   are skipped), for the normal-angle error of correct detections.

use crate::frame::Cloud;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use thiserror::Error;

/// A label image or normals file that cannot be read.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExchangeError {
    /// The label image does not hold `width * height` little-endian u16 values.
    #[error("label image has {found} bytes, expected {expected} ({width}x{height} u16 values)")]
    LabelsLength {
        /// Bytes found.
        found: usize,
        /// Bytes expected.
        expected: usize,
        /// Width of the frame [px].
        width: usize,
        /// Height of the frame [px].
        height: usize,
    },
    /// A line of a normals file is not `id nx ny nz` with a non-zero u16 id and a finite,
    /// non-zero vector, or repeats an id.
    #[error("normals line {line}: {problem}")]
    NormalsLine {
        /// Line number, from 1.
        line: usize,
        /// What is wrong.
        problem: String,
    },
}

/// The cloud's points as the points file: three little-endian f32 per pixel [m], zeros where
/// the pixel has no return.
pub fn encode_points(cloud: &Cloud) -> Vec<u8> {
    let mut out = Vec::with_capacity(cloud.points.len() * 12);
    for (p, &valid) in cloud.points.iter().zip(&cloud.valid) {
        let p = if valid { *p } else { Vector3::zeros() };
        for c in [p.x, p.y, p.z] {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out
}

/// A label image as little-endian u16 values.
pub fn encode_labels(labels: &[u16]) -> Vec<u8> {
    labels.iter().flat_map(|l| l.to_le_bytes()).collect()
}

/// The label image of a `width` x `height` frame from little-endian u16 values.
///
/// # Errors
/// [`ExchangeError::LabelsLength`] unless `bytes` holds exactly `width * height` values.
pub fn decode_labels(bytes: &[u8], width: usize, height: usize) -> Result<Vec<u16>, ExchangeError> {
    let expected = width * height * 2;
    if bytes.len() != expected {
        return Err(ExchangeError::LabelsLength {
            found: bytes.len(),
            expected,
            width,
            height,
        });
    }
    Ok(bytes
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect())
}

/// The normals file of `normals` (region id -> normal), in ascending id order, each component
/// written so that it reads back to the same f64.
pub fn encode_normals(normals: &BTreeMap<u16, Vector3<f64>>) -> String {
    normals
        .iter()
        .map(|(id, n)| format!("{id} {:?} {:?} {:?}\n", n.x, n.y, n.z))
        .collect()
}

/// Region id -> normal from a normals file.
///
/// # Errors
/// [`ExchangeError::NormalsLine`] for a line that is not `id nx ny nz`, whose id is 0 or not a
/// u16, whose vector is not finite or zero, or whose id came before.
pub fn decode_normals(text: &str) -> Result<BTreeMap<u16, Vector3<f64>>, ExchangeError> {
    let mut out = BTreeMap::new();
    for (k, line) in text.lines().enumerate() {
        let err = |problem: String| ExchangeError::NormalsLine {
            line: k + 1,
            problem,
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [id, x, y, z] = fields[..] else {
            return Err(err(format!(
                "{} fields, expected 4 (id nx ny nz)",
                fields.len()
            )));
        };
        let id: u16 = id
            .parse()
            .map_err(|_| err(format!("id `{id}` is not an integer in 1..=65535")))?;
        if id == 0 {
            return Err(err("id 0 means no region".into()));
        }
        let mut v = [0.0f64; 3];
        for (slot, s) in v.iter_mut().zip([x, y, z]) {
            *slot = s
                .parse()
                .map_err(|_| err(format!("`{s}` is not a number")))?;
        }
        let n = Vector3::from(v);
        if !n.iter().all(|c| c.is_finite()) || n.norm_squared() == 0.0 {
            return Err(err(format!(
                "normal ({}, {}, {}) is not a finite non-zero vector",
                n.x, n.y, n.z
            )));
        }
        if out.insert(id, n).is_some() {
            return Err(err(format!("id {id} appears twice")));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_and_normals_read_back_as_written() {
        let labels = vec![0, 1, 2, 65535, 7, 0];
        assert_eq!(decode_labels(&encode_labels(&labels), 3, 2), Ok(labels));
        let normals = BTreeMap::from([
            (1, Vector3::new(0.1, -0.2, 0.9746794344808963)),
            (40, Vector3::new(-1e-17, 1.0 / 3.0, -std::f64::consts::PI)),
        ]);
        assert_eq!(decode_normals(&encode_normals(&normals)), Ok(normals));
    }

    #[test]
    fn points_file_holds_the_valid_points_and_zeros() {
        let cloud = Cloud {
            points: vec![Vector3::new(1.0, 2.0, 3.0), Vector3::new(9.0, 9.0, 9.0)],
            valid: vec![true, false],
            ..Cloud::default()
        };
        let bytes = encode_points(&cloud);
        let f: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(f, vec![1.0, 2.0, 3.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn wrong_label_lengths_are_named() {
        let e = decode_labels(&[0; 11], 3, 2);
        let want = ExchangeError::LabelsLength {
            found: 11,
            expected: 12,
            width: 3,
            height: 2,
        };
        assert!(want.to_string().contains("expected 12"));
        assert_eq!(e, Err(want));
    }

    #[test]
    fn bad_normals_lines_are_named_by_number() {
        let line_of = |text: &str| match decode_normals(text) {
            Err(ExchangeError::NormalsLine { line, .. }) => line,
            other => panic!("{text:?}: {other:?}"),
        };
        assert_eq!(line_of("1 0 0 1\n2 0 1"), 2);
        assert_eq!(line_of("# header\n\n0 0 0 1"), 3);
        assert_eq!(line_of("70000 0 0 1"), 1);
        assert_eq!(line_of("1 0 NaN 1"), 1);
        assert_eq!(line_of("1 0 0 0"), 1);
        assert_eq!(line_of("1 0 x 1"), 1);
        assert_eq!(line_of("3 0 0 1\n3 1 0 0"), 2);
        assert_eq!(
            decode_normals("# id nx ny nz\n\n5 0 0 -2\n").map(|m| m.len()),
            Ok(1)
        );
    }
}
