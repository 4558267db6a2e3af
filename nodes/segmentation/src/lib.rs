//! Segmentation of range images into a composite symbolic feature map: VISTA phases 1 and 2 of
//! ERIM's 1988 docking paper (section 4).
//!
//! Pipeline of [`segment`]:
//! 1. [`frame::back_project`]: every pixel to 3D with the angular model of ScanInfo, each row
//!    rotated by its recorded platform attitude into the frame at the mid-scan stamp (the paper's
//!    egocentric-to-world correction of roll, pitch and yaw).
//! 2. [`local::local_fits`]: a plane fitted to the (2h+1)^2 window of every pixel from box-summed
//!    moments (O(1) per pixel); residual judged against the range-noise model gives the state
//!    image: flat / step / roof / invalid ([`STATE_FLAT`] ...).
//! 3. Grouping: smooth flat pixels grow into regions, each explained by the lowest-order model
//!    (plane, cylinder, sphere: Besl and Jain's variable order), split when no model fits,
//!    merged when noise split a surface, small regions counted as noise, boundaries reclaimed.
//! 4. [`features`]: surfaces, edges, vertices and the adjacency graph.
//!
//! [`eval::hoover_metrics`] scores a label image against ground truth (Hoover et al. 1996) and
//! [`eval_scanner`] does so on scanner_driver scenarios (the `segmentation_eval` command);
//! [`exchange`] holds the files that let that command score another segmenter on the same frames;
//! [`msgs`] converts from and to the ROS messages of `fts_msgs`; [`assembler`] matches the four
//! scanner topics of a frame by stamp for the node.
//!
//! # Example
//! ```
//! use segmentation::{segment, synthetic, SegmentationParams};
//! let scene = synthetic::Scene::box_on_wall();
//! use rand::SeedableRng;
//! let mut rng = rand::rngs::StdRng::seed_from_u64(7);
//! let frame = synthetic::render(&scene, &synthetic::Camera::default(), &mut rng).frame;
//! let seg = segment(&frame, &SegmentationParams::default()).expect("valid frame");
//! assert!(seg.surfaces.len() >= 3);
//! ```

#![warn(missing_docs)]

pub mod assembler;
mod error;
pub mod eval;
pub mod eval_scanner;
pub mod exchange;
pub mod features;
pub mod fit;
pub mod frame;
pub mod grow;
pub mod local;
pub mod markers;
pub mod msgs;
mod params;
pub mod synthetic;

pub use error::SegmentationError;
pub use features::{EdgeFeature, EdgeKind, SurfaceFeature, VertexFeature};
pub use fit::{SurfaceFit, SurfaceModel};
pub use frame::{RangeFrame, Stamp};
pub use local::{STATE_FLAT, STATE_INVALID, STATE_ROOF, STATE_STEP};
pub use params::SegmentationParams;

/// The result of segmenting one frame.
#[derive(Clone, Debug)]
pub struct Segmentation {
    /// Width [px].
    pub width: usize,
    /// Height [px].
    pub height: usize,
    /// Stamp of the frame.
    pub stamp: Stamp,
    /// Frame id of the frame.
    pub frame_id: String,
    /// State of every pixel ([`STATE_INVALID`], [`STATE_FLAT`], [`STATE_ROOF`], [`STATE_STEP`]).
    pub states: Vec<u8>,
    /// Surface id of every pixel, 0 = none.
    pub labels: Vec<u16>,
    /// Surfaces; `surfaces[k].id == k + 1`.
    pub surfaces: Vec<SurfaceFeature>,
    /// Edges between adjacent surfaces.
    pub edges: Vec<EdgeFeature>,
    /// Vertices where three surfaces meet.
    pub vertices: Vec<VertexFeature>,
    /// Regions below the size threshold.
    pub noise_regions: u32,
    /// Pixels of the noise regions.
    pub noise_pixels: u32,
    /// Pixels with a return.
    pub valid_pixels: u32,
    /// Valid pixels whose range sigma was unusable and replaced by the floor.
    pub sanitized_sigma_pixels: u32,
}

/// Segments frames with one validated parameter set, keeping the per-frame buffers of the
/// back-projection, the local fits and the grouping between calls (no allocation and page
/// faults per frame for them; only the result is allocated).
///
/// # Example
/// ```
/// use segmentation::{Segmenter, synthetic, SegmentationParams};
/// use rand::SeedableRng;
/// let scene = synthetic::Scene::box_on_wall();
/// let mut rng = rand::rngs::StdRng::seed_from_u64(7);
/// let frame = synthetic::render(&scene, &synthetic::Camera::default(), &mut rng).frame;
/// let mut segmenter = Segmenter::new(SegmentationParams::default()).expect("valid parameters");
/// let seg = segmenter.segment(&frame).expect("valid frame");
/// assert!(seg.surfaces.len() >= 3);
/// ```
#[derive(Debug)]
pub struct Segmenter {
    params: SegmentationParams,
    buffers: Buffers,
}

/// The per-frame buffers of every phase, kept between frames by [`Segmenter`].
#[derive(Debug, Default)]
struct Buffers {
    cloud: frame::Cloud,
    local_scratch: local::LocalScratch,
    local: local::LocalFits,
    grow: grow::Scratch,
}

impl Segmenter {
    /// A segmenter for `params`.
    ///
    /// # Errors
    /// [`SegmentationError::Parameter`] for parameters out of range.
    pub fn new(params: SegmentationParams) -> Result<Self, SegmentationError> {
        params.validate()?;
        Ok(Self {
            params,
            buffers: Buffers::default(),
        })
    }

    /// The parameters (validated).
    pub fn params(&self) -> &SegmentationParams {
        &self.params
    }

    /// Replaces the parameters (e.g. after `ros2 param set`), keeping the buffers.
    ///
    /// # Errors
    /// [`SegmentationError::Parameter`] for parameters out of range; the old ones are kept.
    pub fn set_params(&mut self, params: SegmentationParams) -> Result<(), SegmentationError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// The back-projection of the last frame given to [`Self::segment`] (its points in the
    /// frame's reference frame, one per pixel; empty before the first frame), for
    /// [`Segmentation::labelled_cloud`].
    pub fn cloud(&self) -> &frame::Cloud {
        &self.buffers.cloud
    }

    /// Segments one frame (phases 1 and 2).
    ///
    /// # Errors
    /// [`SegmentationError::AllInvalid`] when the frame has no valid pixel.
    pub fn segment(&mut self, frame: &RangeFrame) -> Result<Segmentation, SegmentationError> {
        segment_with(frame, &self.params, &mut self.buffers)
    }
}

/// Segments one frame (phases 1 and 2). A thin wrapper; [`Segmenter`] keeps its buffers
/// between frames.
///
/// # Errors
/// [`SegmentationError::Parameter`] for parameters out of range, [`SegmentationError::AllInvalid`]
/// when the frame has no valid pixel.
pub fn segment(
    frame: &RangeFrame,
    params: &SegmentationParams,
) -> Result<Segmentation, SegmentationError> {
    params.validate()?;
    segment_with(frame, params, &mut Buffers::default())
}

fn segment_with(
    frame: &RangeFrame,
    params: &SegmentationParams,
    buffers: &mut Buffers,
) -> Result<Segmentation, SegmentationError> {
    let Buffers {
        cloud,
        local_scratch,
        local,
        grow: scratch,
    } = buffers;
    frame::back_project_into(frame, cloud);
    let (valid_pixels, sanitized_sigma_pixels) = (cloud.valid_pixels, cloud.sanitized_sigma_pixels);
    if valid_pixels == 0 {
        return Err(SegmentationError::AllInvalid);
    }
    local::local_fits_into(frame, cloud, params, local_scratch, local);
    let ctx = grow::Ctx {
        frame,
        cloud,
        local,
        params,
    };
    let grouping = grow::group(&ctx, scratch);
    let (surfaces, edges, vertices) = features::build(frame, cloud, params, &grouping);
    let labels = grouping
        .labels
        .iter()
        .map(|&l| l.min(u16::MAX as u32) as u16)
        .collect();
    scratch.recycle(grouping.labels);
    Ok(Segmentation {
        width: frame.width,
        height: frame.height,
        stamp: frame.stamp,
        frame_id: frame.frame_id.clone(),
        states: local.states.clone(),
        labels,
        surfaces,
        edges,
        vertices,
        noise_regions: grouping.noise_regions,
        noise_pixels: grouping.noise_pixels,
        valid_pixels: valid_pixels as u32,
        sanitized_sigma_pixels: sanitized_sigma_pixels as u32,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// Buffers kept from earlier frames (of other sizes and contents, and of the same size with
    /// other parts without return) do not change a result: a reused [`Segmenter`] gives what a
    /// fresh [`segment`] gives, bit for bit.
    #[test]
    fn reused_segmenter_equals_fresh_segment() {
        let scene = synthetic::Scene::box_on_wall();
        let cams = [
            synthetic::Camera::default(),
            synthetic::Camera {
                width: 97,
                height: 61,
                ..synthetic::Camera::default()
            },
        ];
        let frames: Vec<RangeFrame> = cams
            .iter()
            .map(|c| synthetic::render(&scene, c, &mut StdRng::seed_from_u64(9)).frame)
            .collect();
        // Frames of one size whose returns are cut to parts that change from frame to frame
        // (the cells without return that the buffers keep from one frame to the next).
        let masks: [fn(usize, usize) -> bool; 3] = [
            |i, j| (10..40).contains(&i) || j < 20,
            |i, j| i > 25 && (j / 9) % 2 == 0,
            |i, j| (5..50).contains(&i) && (15..70).contains(&j),
        ];
        let cut: Vec<RangeFrame> = masks
            .iter()
            .enumerate()
            .map(|(k, &keep)| {
                let mut rng = StdRng::seed_from_u64(10 + k as u64);
                synthetic::without_returns_outside(
                    synthetic::render(&scene, &cams[1], &mut rng).frame,
                    keep,
                )
            })
            .collect();
        let params = SegmentationParams::default();
        let mut segmenter = Segmenter::new(params.clone()).unwrap();
        let sequence = frames.iter().chain(&cut).chain(frames.iter().rev());
        for (k, f) in sequence.enumerate() {
            let reused = segmenter.segment(f).unwrap();
            let fresh = segment(f, &params).unwrap();
            // The whole box on its wall shows three surfaces or more; a cut frame one at least.
            let whole = k < frames.len() || k >= frames.len() + cut.len();
            assert!(fresh.surfaces.len() >= if whole { 3 } else { 1 });
            assert_eq!(format!("{reused:?}"), format!("{fresh:?}"));
        }
    }

    /// The back-projection's counts are the frame's own, on ranges and sigmas of every kind
    /// (NaN, infinite, negative, zero, -0).
    #[test]
    fn back_projection_counts_are_the_frames_counts() {
        let scene = synthetic::Scene::box_on_wall();
        let mut frame = synthetic::render(
            &scene,
            &synthetic::Camera::default(),
            &mut StdRng::seed_from_u64(3),
        )
        .frame;
        let odd = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            0.0,
            -0.0,
            2.0,
        ];
        let n = frame.range_m.len();
        for k in 0..n.min(7 * 7 * 20) {
            frame.range_m[k] = odd[k % 7];
            frame.range_sigma_m[k] = odd[(k / 7) % 7];
        }
        let cloud = frame::back_project(&frame);
        let (valid, sanitized) = (cloud.valid_pixels, cloud.sanitized_sigma_pixels);
        assert_eq!(valid, frame.valid_pixels());
        assert_eq!(sanitized, frame.sanitized_sigma_pixels());
        assert!(sanitized > 0 && valid < n);
    }
}
