//! Conversions between the ROS messages of `fts_msgs` and the library types: the four scanner
//! topics into a [`RangeFrame`], a [`Segmentation`] into `fts_msgs/FeatureMap`, the mono8
//! state and 16UC1 label images, and for display the rgb8 label image and the labelled point
//! cloud.

use crate::{RangeFrame, Segmentation, SegmentationError, Stamp};
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::geometry_msgs::{Point, Vector3 as MsgVector3};
use fts_msgs::image::{ImageError, Pixel, image_from_pixels, pixels_from_image};
use fts_msgs::msg::{Edge, FeatureMap, ScanInfo, Surface, Vertex};
use fts_msgs::sensor_msgs::{Image, PointCloud2, PointField};
use fts_msgs::std_msgs::Header;
use nalgebra::Vector3;

fn image_error(image: &'static str, e: ImageError) -> SegmentationError {
    match e {
        ImageError::WrongEncoding { expected, found } => SegmentationError::Encoding {
            image,
            found,
            expected,
        },
        ImageError::WrongSize { expected, found } => SegmentationError::Size {
            image,
            width: found.0,
            height: found.1,
            expected_width: expected.0,
            expected_height: expected.1,
        },
        other => SegmentationError::Layout {
            image,
            problem: other.to_string(),
        },
    }
}

/// Reads a one-channel image of the given size, naming `image` in errors.
pub fn read_image<P: Pixel>(
    image: &Image,
    name: &'static str,
    width: u32,
    height: u32,
) -> Result<Vec<P>, SegmentationError> {
    if image.encoding != P::ENCODING {
        return Err(SegmentationError::Encoding {
            image: name,
            found: image.encoding.clone(),
            expected: P::ENCODING,
        });
    }
    if (image.width, image.height) != (width, height) {
        return Err(SegmentationError::Size {
            image: name,
            width: image.width,
            height: image.height,
            expected_width: width,
            expected_height: height,
        });
    }
    if image.is_bigendian > 1 {
        return Err(SegmentationError::Layout {
            image: name,
            problem: format!("is_bigendian = {}, expected 0 or 1", image.is_bigendian),
        });
    }
    pixels_from_image::<P>(image).map_err(|e| image_error(name, e))
}

fn stamp_of(t: &Time) -> Stamp {
    Stamp {
        sec: t.sec,
        nanosec: t.nanosec,
    }
}

fn time_of(s: Stamp) -> Time {
    Time {
        sec: s.sec,
        nanosec: s.nanosec,
    }
}

/// Bytes per point of [`Segmentation::labelled_cloud`]: x, y, z and rgb (4 bytes each), label
/// (2), state (1), one byte of padding.
pub const CLOUD_POINT_STEP: u32 = 20;

/// The fields of [`Segmentation::labelled_cloud`]: x, y, z \[m\] and rgb (float32 at 0, 4, 8,
/// 12), label (uint16 at 16), state (uint8 at 18).
pub fn labelled_cloud_fields() -> Vec<PointField> {
    let field = |name: &str, offset, datatype| PointField {
        name: name.to_string(),
        offset,
        datatype,
        count: 1,
    };
    vec![
        field("x", 0, PointField::FLOAT32),
        field("y", 4, PointField::FLOAT32),
        field("z", 8, PointField::FLOAT32),
        field("rgb", 12, PointField::FLOAT32),
        field("label", 16, PointField::UINT16),
        field("state", 18, PointField::UINT8),
    ]
}

/// Largest range taken as a return when the ScanInfo gives no range window \[m\] (the scanner's
/// own `max_range_m` is at most 1e7 m).
pub const MAX_PLAUSIBLE_RANGE_M: f32 = 1e7;

/// Marks as "no return" (NaN) the ranges a scanner with this ScanInfo cannot have measured:
/// outside its window `[min_range_m, max_range_m]` (when the ScanInfo gives one: both finite,
/// `0 <= min < max`) by more than 10 of the pixel's sigmas plus 1 cm, and beyond
/// [`MAX_PLAUSIBLE_RANGE_M`] in any case. Such a pixel (a corrupted value, a unit error) would
/// otherwise be a point kilometres away that moves the frame's moment origin and breaks every
/// fit. Returns how many pixels it marked.
pub fn gate_ranges(range_m: &mut [f32], range_sigma_m: &[f32], scan_info: &ScanInfo) -> usize {
    let (lo, hi) = (scan_info.min_range_m, scan_info.max_range_m);
    let window = (lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo).then_some((lo, hi));
    let mut gated = 0;
    for (r, &s) in range_m.iter_mut().zip(range_sigma_m) {
        if !(r.is_finite() && *r > 0.0) {
            continue;
        }
        let margin = 0.01
            + 10.0
                * if s.is_finite() && s > 0.0 {
                    f64::from(s)
                } else {
                    0.0
                };
        let v = f64::from(*r);
        let outside = window.is_some_and(|(lo, hi)| v < lo - margin || v > hi + margin);
        if outside || *r > MAX_PLAUSIBLE_RANGE_M {
            *r = f32::NAN;
            gated += 1;
        }
    }
    gated
}

impl RangeFrame {
    /// Builds a frame from the scanner topics of one frame, checking encodings (32FC1), sizes,
    /// steps, byte order, that every stamp equals the range image's, and every ScanInfo array
    /// length and value. Ranges outside the ScanInfo's window are no returns ([`gate_ranges`]).
    pub fn from_messages(
        range: &Image,
        range_sigma: &Image,
        reflectance: &Image,
        scan_info: &ScanInfo,
    ) -> Result<RangeFrame, SegmentationError> {
        Self::from_messages_gated(range, range_sigma, reflectance, scan_info).map(|(f, _)| f)
    }

    /// [`RangeFrame::from_messages`], with the number of ranges [`gate_ranges`] marked as no
    /// return (for diagnostics).
    pub fn from_messages_gated(
        range: &Image,
        range_sigma: &Image,
        reflectance: &Image,
        scan_info: &ScanInfo,
    ) -> Result<(RangeFrame, usize), SegmentationError> {
        let (w, h) = (range.width, range.height);
        if w == 0 || h == 0 {
            return Err(SegmentationError::Empty {
                image: "range",
                width: w,
                height: h,
            });
        }
        let stamp = range.header.stamp;
        for (name, t) in [
            ("range_sigma", range_sigma.header.stamp),
            ("reflectance", reflectance.header.stamp),
            ("scan_info", scan_info.header.stamp),
        ] {
            if t != stamp {
                return Err(SegmentationError::StampMismatch {
                    image: name,
                    found_sec: t.sec,
                    found_nanosec: t.nanosec,
                    expected_sec: stamp.sec,
                    expected_nanosec: stamp.nanosec,
                });
            }
        }
        // The four parts must describe one frame: the same frame_id (an empty one, as an rclpy
        // harness may leave it, is not checked).
        let frame = &range.header.frame_id;
        for (name, f) in [
            ("range_sigma", &range_sigma.header.frame_id),
            ("reflectance", &reflectance.header.frame_id),
            ("scan_info", &scan_info.header.frame_id),
        ] {
            if !f.is_empty() && !frame.is_empty() && f != frame {
                return Err(SegmentationError::FrameIdMismatch {
                    image: name,
                    found: f.clone(),
                    expected: frame.clone(),
                });
            }
        }
        if (scan_info.width, scan_info.height) != (w, h) {
            return Err(SegmentationError::Size {
                image: "scan_info",
                width: scan_info.width,
                height: scan_info.height,
                expected_width: w,
                expected_height: h,
            });
        }
        let mut range_m = read_image::<f32>(range, "range", w, h)?;
        let range_sigma_m = read_image::<f32>(range_sigma, "range_sigma", w, h)?;
        let gated = gate_ranges(&mut range_m, &range_sigma_m, scan_info);
        let refl = read_image::<f32>(reflectance, "reflectance", w, h)?;
        let (wu, hu) = (w as usize, h as usize);
        let len = |field: &'static str, found: usize, expected: usize| {
            if found == expected {
                Ok(())
            } else {
                Err(SegmentationError::ScanInfoLength {
                    field,
                    found,
                    expected,
                })
            }
        };
        len("column_azimuth_rad", scan_info.column_azimuth_rad.len(), wu)?;
        len("row_elevation_rad", scan_info.row_elevation_rad.len(), hu)?;
        len("row_time_offset_s", scan_info.row_time_offset_s.len(), hu)?;
        len(
            "column_time_offset_s",
            scan_info.column_time_offset_s.len(),
            wu,
        )?;
        len(
            "row_reference_from_scanner",
            scan_info.row_reference_from_scanner.len(),
            hu,
        )?;
        let mut rots = Vec::with_capacity(hu);
        for (index, q) in scan_info.row_reference_from_scanner.iter().enumerate() {
            let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
            let unit = q
                .to_unit()
                .filter(|_| (norm - 1.0).abs() <= 1e-3)
                .ok_or_else(|| SegmentationError::ScanInfoValue {
                    field: "row_reference_from_scanner",
                    index,
                    problem: format!(
                        "quaternion ({}, {}, {}, {}) has norm {norm}, expected 1",
                        q.x, q.y, q.z, q.w
                    ),
                })?;
            rots.push(unit);
        }
        RangeFrame::new(
            wu,
            hu,
            range_m,
            range_sigma_m,
            refl,
            scan_info.column_azimuth_rad.clone(),
            scan_info.row_elevation_rad.clone(),
            rots,
            stamp_of(&stamp),
            range.header.frame_id.clone(),
        )
        .map(|f| (f, gated))
    }
}

fn pt(v: &Vector3<f64>) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn vec3(v: &Vector3<f64>) -> MsgVector3 {
    MsgVector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

impl Segmentation {
    /// Header of every output message: the frame's stamp and frame id.
    pub fn header(&self) -> Header {
        Header {
            stamp: time_of(self.stamp),
            frame_id: self.frame_id.clone(),
        }
    }

    /// The state image, mono8 with the codes [`crate::STATE_INVALID`] (0), [`crate::STATE_FLAT`]
    /// (1), [`crate::STATE_ROOF`] (2), [`crate::STATE_STEP`] (3).
    pub fn states_image(&self) -> Image {
        image_from_pixels(
            self.header(),
            self.width as u32,
            self.height as u32,
            &self.states,
        )
    }

    /// The label image, 16UC1 surface ids (0 = none); ids are `FeatureMap.surfaces[k].id`.
    pub fn labels_image(&self) -> Image {
        image_from_pixels(
            self.header(),
            self.width as u32,
            self.height as u32,
            &self.labels,
        )
    }

    /// The colour of every pixel for display: a surface's pixels in its colour
    /// ([`crate::markers::surface_rgb8`] of its id, the colour of its markers), the other pixels
    /// by state ([`crate::markers::RGB8_INVALID`], `RGB8_STEP`, `RGB8_ROOF`,
    /// `RGB8_FLAT_UNGROUPED`), in raster order.
    fn pixel_colours(&self) -> impl Iterator<Item = [u8; 3]> + '_ {
        use crate::markers::{
            RGB8_FLAT_UNGROUPED, RGB8_INVALID, RGB8_ROOF, RGB8_STEP, surface_rgb8,
        };
        // The colours of the labels and of the states, computed once.
        let max_label = self.labels.iter().copied().max().unwrap_or(0);
        let palette: Vec<[u8; 3]> = (0..=u32::from(max_label)).map(surface_rgb8).collect();
        let mut by_state = [RGB8_INVALID; 256];
        by_state[usize::from(crate::STATE_STEP)] = RGB8_STEP;
        by_state[usize::from(crate::STATE_ROOF)] = RGB8_ROOF;
        by_state[usize::from(crate::STATE_FLAT)] = RGB8_FLAT_UNGROUPED;
        self.labels.iter().zip(&self.states).map(move |(&l, &s)| {
            if l != 0 {
                palette[usize::from(l)]
            } else {
                by_state[usize::from(s)]
            }
        })
    }

    /// The label image for display (rgb8): each pixel in the colour [`Self::pixel_colours`]
    /// gives it (a surface's pixels in the colour of its markers, the others by state).
    pub fn labels_color_image(&self) -> Image {
        let mut data = vec![0u8; 3 * self.labels.len()];
        for (rgb, c) in data.chunks_exact_mut(3).zip(self.pixel_colours()) {
            rgb.copy_from_slice(&c);
        }
        Image {
            header: self.header(),
            height: self.height as u32,
            width: self.width as u32,
            encoding: fts_msgs::image::encodings::RGB8.to_string(),
            is_bigendian: 0,
            step: 3 * self.width as u32,
            data,
        }
    }

    /// The segmented points for display and for point-cloud tools (RViz's PointCloud2 display,
    /// `sensor_msgs_py.point_cloud2`): organised, `height` x `width`, in the frame's reference
    /// frame (its `frame_id` at its stamp, the egocentric correction applied), with the fields
    /// of [`labelled_cloud_fields`]: x y z \[m\] (NaN where there is no return), rgb (the
    /// pixel's colour in [`Self::labels_color_image`], packed as PCL and RViz read it: the
    /// float32 whose bits are `0x00RRGGBB`), label (the surface id, 0 = none) and state (the
    /// `STATE_*` code). `cloud` is the back-projection of the same frame,
    /// [`crate::Segmenter::cloud`] after the segmentation.
    ///
    /// # Errors
    /// [`SegmentationError::Layout`] (image "cloud") when `cloud` does not hold one point per
    /// pixel of this segmentation.
    pub fn labelled_cloud(
        &self,
        cloud: &crate::frame::Cloud,
    ) -> Result<PointCloud2, SegmentationError> {
        let n = self.width * self.height;
        if cloud.points.len() != n || cloud.valid.len() != n || self.labels.len() != n {
            return Err(SegmentationError::Layout {
                image: "cloud",
                problem: format!(
                    "{} points and {} validity flags for a {}x{} segmentation ({} labels)",
                    cloud.points.len(),
                    cloud.valid.len(),
                    self.width,
                    self.height,
                    self.labels.len()
                ),
            });
        }
        let step = CLOUD_POINT_STEP as usize;
        let mut data = vec![0u8; step * n];
        let pixels = (cloud.points.iter().zip(&cloud.valid))
            .zip(self.labels.iter().zip(&self.states))
            .zip(self.pixel_colours());
        for (out, (((p, &valid), (&label, &state)), [r, g, b])) in
            data.chunks_exact_mut(step).zip(pixels)
        {
            let xyz = if valid {
                [p.x, p.y, p.z]
            } else {
                [f32::NAN; 3]
            };
            for (k, v) in xyz.iter().enumerate() {
                out[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
            }
            out[12..16].copy_from_slice(&u32::from_be_bytes([0, r, g, b]).to_le_bytes());
            out[16..18].copy_from_slice(&label.to_le_bytes());
            out[18] = state;
        }
        Ok(PointCloud2 {
            header: self.header(),
            height: self.height as u32,
            width: self.width as u32,
            fields: labelled_cloud_fields(),
            is_bigendian: false,
            point_step: CLOUD_POINT_STEP,
            row_step: CLOUD_POINT_STEP * self.width as u32,
            data,
            is_dense: self.valid_pixels as usize == n,
        })
    }

    /// The composite symbolic feature map.
    pub fn to_feature_map(&self) -> FeatureMap {
        let surfaces = self
            .surfaces
            .iter()
            .map(|s| {
                let r#type = match s.fit.model {
                    crate::SurfaceModel::Plane { .. } => Surface::TYPE_PLANE,
                    crate::SurfaceModel::Cylinder { .. } => Surface::TYPE_CYLINDER,
                    crate::SurfaceModel::Sphere { .. } => Surface::TYPE_SPHERE,
                    crate::SurfaceModel::Quadric { .. } => Surface::TYPE_QUADRIC,
                };
                let cov = &s.fit.covariance;
                let k = cov.nrows();
                let parameter_covariance = (0..k * k).map(|i| cov[(i / k, i % k)]).collect();
                Surface {
                    id: s.id,
                    r#type,
                    parameters: s.fit.model.parameters(),
                    parameter_covariance,
                    normal: vec3(&s.normal),
                    centroid: pt(&s.centroid),
                    area_m2: s.area_m2,
                    boundary: s.boundary.iter().map(pt).collect(),
                    pixel_count: s.pixel_count,
                    mean_reflectance: s.mean_reflectance,
                    fit_rms_m: s.fit.rms_m,
                    adjacent_surface_ids: s.adjacent_surface_ids.clone(),
                }
            })
            .collect();
        let edges = self
            .edges
            .iter()
            .map(|e| Edge {
                id: e.id,
                r#type: e.kind.code(),
                surface_a: e.surface_a,
                surface_b: e.surface_b,
                occluding_surface: e.occluding_surface,
                start: pt(&e.start),
                end: pt(&e.end),
                direction: vec3(&e.direction),
                dihedral_angle_rad: e.dihedral_angle_rad,
                pixel_count: e.pixel_count,
            })
            .collect();
        let vertices = self
            .vertices
            .iter()
            .map(|v| {
                let mut c = [0.0; 9];
                for (i, x) in c.iter_mut().enumerate() {
                    *x = v.covariance[(i / 3, i % 3)];
                }
                Vertex {
                    id: v.id,
                    position: pt(&v.position),
                    position_covariance: c,
                    surface_ids: v.surface_ids.clone(),
                    edge_ids: v.edge_ids.clone(),
                }
            })
            .collect();
        FeatureMap {
            header: self.header(),
            image_width: self.width as u32,
            image_height: self.height as u32,
            surfaces,
            edges,
            vertices,
            noise_regions: self.noise_regions,
            noise_pixels: self.noise_pixels,
            valid_pixels: self.valid_pixels,
        }
    }
}

/// Reads a ground-truth label image (16UC1 = `fts_msgs::image::encodings::TYPE_16UC1`, e.g. `/fts/sim/labels`) of the given size.
pub fn labels_from_image(
    image: &Image,
    width: u32,
    height: u32,
) -> Result<Vec<u16>, SegmentationError> {
    read_image::<u16>(image, "labels", width, height)
}

/// Messages of a frame (range, range_sigma, reflectance, scan_info) built from a [`RangeFrame`]:
/// the inverse of [`RangeFrame::from_messages`], for tests and replay.
pub fn frame_to_messages(frame: &RangeFrame) -> (Image, Image, Image, ScanInfo) {
    let header = Header {
        stamp: time_of(frame.stamp),
        frame_id: frame.frame_id.clone(),
    };
    let (w, h) = (frame.width as u32, frame.height as u32);
    let info = ScanInfo {
        header: header.clone(),
        width: w,
        height: h,
        column_azimuth_rad: frame.column_azimuth_rad.clone(),
        row_elevation_rad: frame.row_elevation_rad.clone(),
        row_time_offset_s: vec![0.0; frame.height],
        column_time_offset_s: vec![0.0; frame.width],
        row_reference_from_scanner: frame
            .row_reference_from_scanner
            .iter()
            .map(|q| (*q).into())
            .collect(),
        ..Default::default()
    };
    (
        image_from_pixels(header.clone(), w, h, &frame.range_m),
        image_from_pixels(header.clone(), w, h, &frame.range_sigma_m),
        image_from_pixels(header, w, h, &frame.reflectance),
        info,
    )
}
