//! One range frame and its back-projection to 3D (the egocentric-to-common-frame step of the
//! paper's section 4: every row is rotated by the platform attitude recorded for its time).

use crate::SegmentationError;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Time stamp of a frame (mirrors `builtin_interfaces/Time`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

/// A validated range frame: images (row-major, row 0 top) plus the angular model of ScanInfo.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeFrame {
    /// Width [px].
    pub width: usize,
    /// Height [px].
    pub height: usize,
    /// Range [m]; NaN (or non-positive) where there is no return.
    pub range_m: Vec<f32>,
    /// 1-sigma range uncertainty [m].
    pub range_sigma_m: Vec<f32>,
    /// Reflectance 0..1.
    pub reflectance: Vec<f32>,
    /// Azimuth of each column [rad], positive right.
    pub column_azimuth_rad: Vec<f64>,
    /// Elevation of each row [rad], positive up.
    pub row_elevation_rad: Vec<f64>,
    /// Rotation of row i's measurements into the frame at `stamp` (`reference_from_scanner`).
    pub row_reference_from_scanner: Vec<UnitQuaternion<f64>>,
    /// Mid-scan stamp shared by every image of the frame.
    pub stamp: Stamp,
    /// Frame id of the images (the scanner optical frame).
    pub frame_id: String,
}

impl RangeFrame {
    /// Builds a frame from plain arrays, checking every length and the angular model.
    ///
    /// Range pixels that are NaN, infinite or non-positive are "no return". A range sigma that
    /// is not finite or negative at a valid pixel is replaced by 0 (the residual floor then
    /// applies); [`RangeFrame::sanitized_sigma_pixels`] counts them for diagnostics.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        width: usize,
        height: usize,
        range_m: Vec<f32>,
        range_sigma_m: Vec<f32>,
        reflectance: Vec<f32>,
        column_azimuth_rad: Vec<f64>,
        row_elevation_rad: Vec<f64>,
        row_reference_from_scanner: Vec<UnitQuaternion<f64>>,
        stamp: Stamp,
        frame_id: String,
    ) -> Result<Self, SegmentationError> {
        if width == 0 || height == 0 {
            return Err(SegmentationError::Empty {
                image: "range",
                width: width as u32,
                height: height as u32,
            });
        }
        let n = width * height;
        for (image, len) in [
            ("range", range_m.len()),
            ("range_sigma", range_sigma_m.len()),
            ("reflectance", reflectance.len()),
        ] {
            if len != n {
                return Err(SegmentationError::Layout {
                    image,
                    problem: format!("{len} pixels, expected {width}x{height} = {n}"),
                });
            }
        }
        let len_check = |field: &'static str, found: usize, expected: usize| {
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
        len_check("column_azimuth_rad", column_azimuth_rad.len(), width)?;
        len_check("row_elevation_rad", row_elevation_rad.len(), height)?;
        len_check(
            "row_reference_from_scanner",
            row_reference_from_scanner.len(),
            height,
        )?;
        for (field, values) in [
            ("column_azimuth_rad", &column_azimuth_rad),
            ("row_elevation_rad", &row_elevation_rad),
        ] {
            for (index, v) in values.iter().enumerate() {
                if !v.is_finite() || v.abs() > std::f64::consts::PI {
                    return Err(SegmentationError::ScanInfoValue {
                        field,
                        index,
                        problem: format!("{v} is not a finite angle in [-pi, pi]"),
                    });
                }
            }
        }
        // A raster's angles run one way: columns and rows in strictly monotonic order (equal or
        // shuffled angles put several pixels on one ray, and every window fit breaks).
        for (field, values) in [
            ("column_azimuth_rad", &column_azimuth_rad),
            ("row_elevation_rad", &row_elevation_rad),
        ] {
            let rising = values.len() < 2 || values[1] > values[0];
            if let Some(index) = values
                .windows(2)
                .position(|p| if rising { p[1] <= p[0] } else { p[1] >= p[0] })
            {
                return Err(SegmentationError::ScanInfoValue {
                    field,
                    index: index + 1,
                    problem: format!(
                        "{} after {}: the angles must be strictly {}",
                        values[index + 1],
                        values[index],
                        if rising { "increasing" } else { "decreasing" }
                    ),
                });
            }
        }
        for (index, q) in row_reference_from_scanner.iter().enumerate() {
            if !q.coords.iter().all(|c| c.is_finite()) {
                return Err(SegmentationError::ScanInfoValue {
                    field: "row_reference_from_scanner",
                    index,
                    problem: "quaternion is not finite".into(),
                });
            }
        }
        let frame = Self {
            width,
            height,
            range_m,
            range_sigma_m,
            reflectance,
            column_azimuth_rad,
            row_elevation_rad,
            row_reference_from_scanner,
            stamp,
            frame_id,
        };
        Ok(frame)
    }

    /// True where pixel `idx` has a return.
    #[inline]
    pub fn is_valid(&self, idx: usize) -> bool {
        let r = self.range_m[idx];
        r.is_finite() && r > 0.0
    }

    /// Number of pixels with a return.
    pub fn valid_pixels(&self) -> usize {
        (0..self.range_m.len())
            .filter(|&i| self.is_valid(i))
            .count()
    }

    /// Valid pixels whose range sigma was not usable (non-finite or negative).
    pub fn sanitized_sigma_pixels(&self) -> usize {
        (0..self.range_m.len())
            .filter(|&i| {
                self.is_valid(i)
                    && !(self.range_sigma_m[i].is_finite() && self.range_sigma_m[i] >= 0.0)
            })
            .count()
    }

    /// Sigma of pixel `idx` [m] (0 where unusable).
    #[inline]
    pub fn sigma(&self, idx: usize) -> f64 {
        let s = self.range_sigma_m[idx];
        if s.is_finite() && s >= 0.0 {
            s as f64
        } else {
            0.0
        }
    }

    /// Unit ray of pixel (row, col) in the scanner optical frame at the row's time.
    pub fn ray_scanner(&self, row: usize, col: usize) -> Vector3<f64> {
        let (se, ce) = self.row_elevation_rad[row].sin_cos();
        let (sa, ca) = self.column_azimuth_rad[col].sin_cos();
        Vector3::new(ce * sa, -se, ce * ca)
    }

    /// Angular pitch of column `col` and row `row` [rad] (centred differences; one-sided at the
    /// border; a 1-pixel image uses 1 mrad).
    pub fn pixel_pitch_rad(&self, row: usize, col: usize) -> (f64, f64) {
        (self.column_pitch_rad(col), self.row_pitch_rad(row))
    }

    /// Angular pitch of column `col` [rad] (the first of [`RangeFrame::pixel_pitch_rad`]).
    #[inline]
    pub fn column_pitch_rad(&self, col: usize) -> f64 {
        pitch_at(&self.column_azimuth_rad, col)
    }

    /// Angular pitch of row `row` [rad] (the second of [`RangeFrame::pixel_pitch_rad`]).
    #[inline]
    pub fn row_pitch_rad(&self, row: usize) -> f64 {
        pitch_at(&self.row_elevation_rad, row)
    }
}

/// Centred difference of the angles `v` at `i` (one-sided at the ends; 1 mrad for fewer than
/// two angles), at least 1e-9 rad.
#[inline]
fn pitch_at(v: &[f64], i: usize) -> f64 {
    let n = v.len();
    if n < 2 {
        return 1e-3;
    }
    let (a, b) = if i == 0 {
        (0, 1)
    } else if i == n - 1 {
        (n - 2, n - 1)
    } else {
        (i - 1, i + 1)
    };
    ((v[b] - v[a]) / (b - a) as f64).abs().max(1e-9)
}

/// Back-projected frame: unit rays and 3D points in the common (reference) frame.
///
/// The per-pixel images are stored as f32 (computed in f64 and rounded): a point 100 m away
/// is kept to 4 um, a ray to 6e-8 rad, far below the range noise, while every stage that reads
/// them moves half the bytes. [`Cloud::point`], [`Cloud::ray`] and [`Cloud::sigma_m`] give
/// them as f64, in which all arithmetic is done.
#[derive(Clone, Debug, Default)]
pub struct Cloud {
    /// Unit ray of each pixel in the reference frame (after the per-row rotation).
    pub rays: Vec<Vector3<f32>>,
    /// Point of each pixel in the reference frame [m]; zero where invalid.
    pub points: Vec<Vector3<f32>>,
    /// Validity of each pixel.
    pub valid: Vec<bool>,
    /// Range sigma of each pixel [m] (0 where unusable or invalid): the frame's f32 value.
    pub sigma: Vec<f32>,
    /// Mean of the valid points [m]: the origin of all moment sums (numerical conditioning).
    pub origin: Vector3<f64>,
    /// Pixels with a return ([`RangeFrame::valid_pixels`]).
    pub valid_pixels: usize,
    /// Pixels with a return whose sigma was unusable ([`RangeFrame::sanitized_sigma_pixels`]).
    pub sanitized_sigma_pixels: usize,
    /// Per row i, `[a, b, c]` with `rays[i * width + j]` the f32 rounding of
    /// `sin(az_j) a + cos(az_j) b + c` (as computed, in f64): `a = cos(el_i) R_i x`,
    /// `b = cos(el_i) R_i z`, `c = -sin(el_i) R_i y` for the row's rotation `R_i`. Lets a dot
    /// product with a ray cost two multiply-adds.
    pub row_ray_basis: Vec<[Vector3<f64>; 3]>,
    /// `(sin, cos)` of each column's azimuth.
    pub column_sin_cos: Vec<(f64, f64)>,
}

impl Cloud {
    /// Point of pixel `p` [m] in f64.
    #[inline(always)]
    pub fn point(&self, p: usize) -> Vector3<f64> {
        self.points[p].cast()
    }

    /// Unit ray of pixel `p` in f64.
    #[inline(always)]
    pub fn ray(&self, p: usize) -> Vector3<f64> {
        self.rays[p].cast()
    }

    /// Range sigma of pixel `p` [m] in f64.
    #[inline(always)]
    pub fn sigma_m(&self, p: usize) -> f64 {
        f64::from(self.sigma[p])
    }

    /// [`Cloud::point`] and [`Cloud::ray`] of the pixel at `row`, `col` with a return of
    /// `range_m`, recomputed from the row basis by the back-projection's arithmetic (bit for
    /// bit the values the images hold): reads the range alone, not the point and ray images.
    #[inline(always)]
    pub fn point_ray_at(
        &self,
        range_m: f32,
        row: usize,
        col: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let ray = basis_ray(&self.row_ray_basis[row], self.column_sin_cos[col]);
        let rf = f64::from(range_m);
        let p = Vector3::new(ray.x * rf, ray.y * rf, ray.z * rf);
        (p.cast::<f32>().cast(), ray.cast::<f32>().cast())
    }

    /// [`Cloud::ray`] of the pixel at `row`, `col`, recomputed from the row basis (bit for bit
    /// the value the image holds, without reading it).
    #[inline(always)]
    pub fn ray_at(&self, row: usize, col: usize) -> Vector3<f64> {
        basis_ray(&self.row_ray_basis[row], self.column_sin_cos[col])
            .cast::<f32>()
            .cast()
    }

    /// `n . rays[i * width + j]` from the row basis (equal up to rounding).
    #[inline]
    pub fn ray_dot(&self, n: &Vector3<f64>, row: usize, col: usize) -> f64 {
        let [a, b, c] = &self.row_ray_basis[row];
        let (sa, ca) = self.column_sin_cos[col];
        sa * n.dot(a) + ca * n.dot(b) + n.dot(c)
    }
}

/// The ray of a pixel in f64 from its row's basis `[a, b, c]` ([`Cloud::row_ray_basis`]) and
/// its column's `(sin, cos)` of azimuth: `sin a + cos b + c`.
#[inline(always)]
fn basis_ray([a, b, c]: &[Vector3<f64>; 3], (sa, ca): (f64, f64)) -> Vector3<f64> {
    Vector3::new(
        sa * a.x + ca * b.x + c.x,
        sa * a.y + ca * b.y + c.y,
        sa * a.z + ca * b.z + c.z,
    )
}

/// Back-projects every pixel: `p = row_reference_from_scanner[i] * (range * d_ij)`.
///
/// Allocates the cloud; [`back_project_into`] reuses one across frames.
pub fn back_project(frame: &RangeFrame) -> Cloud {
    let mut cloud = Cloud::default();
    back_project_into(frame, &mut cloud);
    cloud
}

/// [`back_project`] into `cloud`, reusing its buffers (its previous contents do not matter).
///
/// # Performance
/// One sine/cosine per row and column; per pixel the ray is
/// `cos(el) (sin(az) R x + cos(az) R z) - sin(el) R y` with the row's rotation `R` (three
/// multiply-adds per component), then the point and validity.
pub fn back_project_into(frame: &RangeFrame, cloud: &mut Cloud) {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    let Cloud {
        rays,
        points,
        valid,
        sigma,
        origin,
        valid_pixels,
        sanitized_sigma_pixels,
        row_ray_basis,
        column_sin_cos,
    } = cloud;
    // Every pixel is written below; resizing keeps the allocation of a previous frame (the
    // stale values are overwritten, the loop then has no capacity checks and vectorises).
    rays.resize(n, Vector3::zeros());
    points.resize(n, Vector3::zeros());
    valid.resize(n, false);
    sigma.resize(n, 0.0);
    column_sin_cos.clear();
    column_sin_cos.extend(frame.column_azimuth_rad.iter().map(|a| a.sin_cos()));
    row_ray_basis.clear();
    row_ray_basis.extend(
        frame
            .row_elevation_rad
            .iter()
            .zip(&frame.row_reference_from_scanner)
            .map(|(el, q)| {
                let (se, ce) = el.sin_cos();
                let rot: Matrix3<f64> = q.to_rotation_matrix().into_inner();
                // rot * (ce sa, -se, ce ca) = sa (ce rot_x) + ca (ce rot_z) + (-se rot_y).
                [rot.column(0) * ce, rot.column(2) * ce, rot.column(1) * -se]
            }),
    );
    // One pass per row, without branches: an invalid pixel adds +0 to the sum of the points
    // (which starts at +0 and so never is -0: the sum is the one of the valid points alone).
    let (mut sx, mut sy, mut sz) = (0.0f64, 0.0f64, 0.0f64);
    let (mut count, mut sanitized) = (0usize, 0usize);
    for (i, basis) in row_ray_basis.iter().enumerate() {
        let row = i * w..(i + 1) * w;
        let pixels = frame.range_m[row.clone()]
            .iter()
            .zip(&frame.range_sigma_m[row.clone()])
            .zip(column_sin_cos.iter())
            .zip(rays[row.clone()].iter_mut())
            .zip(points[row.clone()].iter_mut())
            .zip(valid[row.clone()].iter_mut())
            .zip(sigma[row].iter_mut());
        for ((((((&r, &sr), &sin_cos), ray_out), p_out), v_out), s_out) in pixels {
            let ray = basis_ray(basis, sin_cos);
            // Same tests as `RangeFrame::is_valid` and `RangeFrame::sigma`.
            let v = r.is_finite() & (r > 0.0);
            let rf = r as f64;
            let p = Vector3::new(
                if v { ray.x * rf } else { 0.0 },
                if v { ray.y * rf } else { 0.0 },
                if v { ray.z * rf } else { 0.0 },
            );
            *ray_out = ray.cast();
            *p_out = p.cast();
            *v_out = v;
            let usable = sr.is_finite() & (sr >= 0.0);
            *s_out = if v & usable { sr } else { 0.0 };
            sanitized += (v & !usable) as usize;
            sx += p.x;
            sy += p.y;
            sz += p.z;
            count += v as usize;
        }
    }
    (*valid_pixels, *sanitized_sigma_pixels) = (count, sanitized);
    let sum = Vector3::new(sx, sy, sz);
    *origin = if count > 0 {
        sum / count as f64
    } else {
        Vector3::zeros()
    };
}
