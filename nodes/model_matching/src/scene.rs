//! The matcher's view of one frame: the symbolic feature map (VISTA phase 2 output) as plain nalgebra
//! types, and the optional raw range frame used for verification. Conversion from and checks of the
//! `fts_msgs` messages are in [`crate::convert`].

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};

/// Geometric kind of a scene surface, in the scanner optical frame.
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceKind {
    /// `normal · x = offset_m`, normal towards the sensor (outward for a visible face).
    Plane {
        /// Unit normal.
        normal: Vector3<f64>,
        /// Offset [m].
        offset_m: f64,
    },
    /// Cylinder: unit axis, a point on the axis (nearest the centroid), radius.
    Cylinder {
        /// Unit axis (sign arbitrary).
        axis: Vector3<f64>,
        /// Point on the axis [m].
        point: Point3<f64>,
        /// Radius [m].
        radius_m: f64,
    },
    /// Sphere.
    Sphere {
        /// Centre [m].
        center: Point3<f64>,
        /// Radius [m].
        radius_m: f64,
    },
}

/// One surface of the feature map.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSurface {
    /// Id in the feature map.
    pub id: u32,
    /// Geometry.
    pub kind: SurfaceKind,
    /// Unit outward normal at the centroid.
    pub normal: Vector3<f64>,
    /// Centroid of the visible region [m].
    pub centroid: Point3<f64>,
    /// Visible area [m²].
    pub area_m2: f64,
    /// Pixels in the region.
    pub pixel_count: u32,
    /// RMS point-to-surface fit residual [m].
    pub fit_rms_m: f64,
    /// 1-sigma uncertainty of the normal direction [rad] (from the parameter covariance).
    pub normal_sigma_rad: f64,
    /// 1-sigma uncertainty of the offset along the normal at the centroid [m].
    pub offset_sigma_m: f64,
    /// Ids of adjacent surfaces.
    pub adjacent: Vec<u32>,
}

/// Type of a feature-map edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeType {
    /// Convex roof edge (box edge seen from outside).
    ConvexRoof,
    /// Concave roof edge (crease).
    ConcaveRoof,
    /// Occluding step: the surfaces are not physically joined here.
    OccludingStep,
}

/// An edge between two scene surfaces.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEdge {
    /// Edge type.
    pub edge_type: EdgeType,
    /// First surface id.
    pub surface_a: u32,
    /// Second surface id.
    pub surface_b: u32,
}

/// A vertex where three or more scene surfaces meet.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneVertex {
    /// Position [m].
    pub position: Point3<f64>,
    /// Covariance [m²].
    pub covariance: Matrix3<f64>,
    /// Surfaces meeting here.
    pub surface_ids: Vec<u32>,
}

/// The symbolic feature map of one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Surfaces.
    pub surfaces: Vec<SceneSurface>,
    /// Edges.
    pub edges: Vec<SceneEdge>,
    /// Vertices.
    pub vertices: Vec<SceneVertex>,
}

impl Scene {
    /// The roof edge type between two surfaces, if the feature map has one.
    pub fn roof_edge(&self, a: u32, b: u32) -> Option<EdgeType> {
        self.edges
            .iter()
            .find(|e| {
                (e.surface_a == a && e.surface_b == b) || (e.surface_a == b && e.surface_b == a)
            })
            .map(|e| e.edge_type)
            .filter(|t| *t != EdgeType::OccludingStep)
    }
}

/// A raw range frame with the angular model of `msgs/fts_msgs/msg/ScanInfo.msg`.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeFrame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Azimuth of each column [rad], positive right.
    pub column_azimuth_rad: Vec<f64>,
    /// Elevation of each row [rad], positive up, row 0 top.
    pub row_elevation_rad: Vec<f64>,
    /// Per-row egocentric correction (`reference_from_scanner` at the row's time); empty = identity.
    pub row_reference_from_scanner: Vec<UnitQuaternion<f64>>,
    /// Range [m], row-major, NaN = no return.
    pub range_m: Vec<f32>,
    /// Time of each row after the stamp [s] (`ScanInfo.row_time_offset_s`); empty = unknown (no
    /// de-skew possible).
    pub row_time_offset_s: Vec<f64>,
    /// Time of each column after its row's time [s] (`ScanInfo.column_time_offset_s`); empty =
    /// unknown.
    pub column_time_offset_s: Vec<f64>,
    /// When set, [`RangeFrame::ray`] moves every return to the stamp with this motion
    /// ([`crate::deskew`]); [`RangeFrame::direction`] and [`RangeFrame::range`] stay raw.
    pub deskew: Option<crate::deskew::TargetMotion>,
}

/// Why a range frame is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RangeFrameError {
    /// Sizes disagree.
    #[error("range frame: {what} has {got} entries, expected {expected}")]
    Size {
        /// The offending array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// An angle or quaternion is not finite.
    #[error("range frame: {what}[{index}] is not finite")]
    NotFinite {
        /// The offending array.
        what: &'static str,
        /// Index.
        index: usize,
    },
}

impl RangeFrame {
    /// Check sizes and finiteness.
    ///
    /// # Errors
    /// [`RangeFrameError`] naming the inconsistent array.
    pub fn validate(&self) -> Result<(), RangeFrameError> {
        let check = |what, got, expected| {
            if got == expected {
                Ok(())
            } else {
                Err(RangeFrameError::Size {
                    what,
                    got,
                    expected,
                })
            }
        };
        check(
            "column_azimuth_rad",
            self.column_azimuth_rad.len(),
            self.width,
        )?;
        check(
            "row_elevation_rad",
            self.row_elevation_rad.len(),
            self.height,
        )?;
        check("range_m", self.range_m.len(), self.width * self.height)?;
        if !(self.row_time_offset_s.is_empty() && self.column_time_offset_s.is_empty()) {
            check(
                "row_time_offset_s",
                self.row_time_offset_s.len(),
                self.height,
            )?;
            check(
                "column_time_offset_s",
                self.column_time_offset_s.len(),
                self.width,
            )?;
        }
        if !self.row_reference_from_scanner.is_empty() {
            check(
                "row_reference_from_scanner",
                self.row_reference_from_scanner.len(),
                self.height,
            )?;
        }
        for (what, v) in [
            ("column_azimuth_rad", &self.column_azimuth_rad),
            ("row_elevation_rad", &self.row_elevation_rad),
            ("row_time_offset_s", &self.row_time_offset_s),
            ("column_time_offset_s", &self.column_time_offset_s),
        ] {
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(RangeFrameError::NotFinite { what, index });
            }
        }
        if let Some(index) = self
            .row_reference_from_scanner
            .iter()
            .position(|q| !q.coords.iter().all(|c| c.is_finite()))
        {
            return Err(RangeFrameError::NotFinite {
                what: "row_reference_from_scanner",
                index,
            });
        }
        Ok(())
    }

    /// Unit direction of pixel (row, col) in the reference optical frame (after the row correction).
    pub fn direction(&self, row: usize, col: usize) -> Vector3<f64> {
        let (el, az) = (self.row_elevation_rad[row], self.column_azimuth_rad[col]);
        let d = Vector3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos());
        match self.row_reference_from_scanner.get(row) {
            Some(q) => q * d,
            None => d,
        }
    }

    /// Range of pixel (row, col) [m], `None` for no return (NaN, non-positive or infinite).
    pub fn range(&self, row: usize, col: usize) -> Option<f64> {
        let r = f64::from(self.range_m[row * self.width + col]);
        (r.is_finite() && r > 0.0).then_some(r)
    }

    /// Direction and range of pixel (row, col) as the matcher uses them: raw, or with
    /// [`RangeFrame::deskew`] set and a return, the point moved back to the stamp (its direction and
    /// distance from the sensor). The range is `None` for no return.
    pub fn ray(&self, row: usize, col: usize) -> (Vector3<f64>, Option<f64>) {
        let d = self.direction(row, col);
        let Some(r) = self.range(row, col) else {
            return (d, None);
        };
        let Some(m) = &self.deskew else {
            return (d, Some(r));
        };
        let p = m.deskew_point(&nalgebra::Point3::from(d * r), self.pixel_time_s(row, col));
        let n = p.coords.norm();
        if n > 0.0 && n.is_finite() {
            (p.coords / n, Some(n))
        } else {
            (d, Some(r))
        }
    }

    /// Number of pixels with a return.
    pub fn valid_pixels(&self) -> usize {
        self.range_m
            .iter()
            .filter(|r| r.is_finite() && **r > 0.0)
            .count()
    }
}
