//! model_matching: VISTA phase 3 of ERIM's 1988 orbital docking paper (section 4) and the pose
//! measurement of section 2, as a middleware-free library.
//!
//! Input: the symbolic feature map of one range frame ([`scene::Scene`], converted from
//! `fts_msgs/FeatureMap` by [`convert`]), optionally the raw range frame ([`scene::RangeFrame`]) for
//! verification and a pose prediction for tracking. Output: [`matcher::MatchOutcome`] — identity and score of
//! every library model, the pose `scanner_from_target` with its covariance, symmetric equivalents,
//! correspondences and feature points — converted to `fts_msgs/ModelMatch` and
//! `geometry_msgs/PoseWithCovarianceStamped` by [`convert`].
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`three_point`] | U, V, W, D from three feature points, orthonormalised | section 2 |
//! | [`model`] | model library prepared for matching (pairwise tables, mesh) | section 4 |
//! | [`matcher`] | interpretation tree, acquisition and tracking, scoring | section 4 |
//! | [`fit`] | pose hypothesis and least-squares refinement, covariance | section 2 |
//! | [`deskew`] | the target's own motion during the scan undone (points and feature map) | — |
//! | [`verify`] | verification against the range points, point-to-plane refinement | — |
//! | [`learn`] | models learnt from range data taken at known poses | section 4 ("in the future") |
//! | [`synthetic`] | ideal feature maps and range frames of a model (tests, benches) | — |
//! | [`coarse`] | centroid of a distant, unresolved target (position only: long-range acquisition) | section 3, Table 1 |
#![warn(missing_docs)]

pub mod coarse;
pub mod convert;
pub mod deskew;
pub mod evaluation;
pub mod fit;
pub mod learn;
pub mod matcher;
pub mod model;
pub mod params;
pub mod scene;
pub mod synthetic;
pub mod three_point;
pub mod verify;

pub use matcher::{MatchOutcome, Matcher, Mode, Prediction};
pub use model::MatchModel;
pub use params::MatchParams;

/// Errors of the model matching library.
#[derive(Debug, thiserror::Error)]
pub enum MatchError {
    /// A parameter is out of range.
    #[error(transparent)]
    Params(#[from] params::ParamError),
    /// The parameter file is not valid YAML or has unknown keys.
    #[error("model_matching parameters: {0}")]
    ParamsYaml(String),
    /// A model file failed to load.
    #[error(transparent)]
    Model(#[from] fts_models::ModelError),
    /// A model cannot be prepared for matching.
    #[error(transparent)]
    ModelPrep(#[from] model::ModelPrepError),
    /// The library has no models (after filtering by `model_ids`).
    #[error(
        "model library is empty: no model to match against (check model_directory and model_ids)"
    )]
    EmptyLibrary,
    /// A `model_ids` entry is not in the library.
    #[error("model_ids names `{id}`, which is not in the library (have: {available})")]
    UnknownModel {
        /// The requested id.
        id: String,
        /// Ids available.
        available: String,
    },
    /// A message is malformed.
    #[error(transparent)]
    Input(#[from] convert::InputError),
}

/// Prepare the models of a library for matching, keeping those named in `ids` (all when empty).
///
/// # Errors
/// [`MatchError::UnknownModel`] for an id not in the library, [`MatchError::ModelPrep`],
/// [`MatchError::EmptyLibrary`].
pub fn prepare_library(
    library: &fts_models::ModelLibrary,
    ids: &[String],
) -> Result<Vec<MatchModel>, MatchError> {
    for id in ids {
        if library.get(id).is_none() {
            return Err(MatchError::UnknownModel {
                id: id.clone(),
                available: library.ids().collect::<Vec<_>>().join(", "),
            });
        }
    }
    let mut out = Vec::new();
    for m in &library.models {
        if ids.is_empty() || ids.contains(&m.id) {
            out.push(MatchModel::new(m)?);
        }
    }
    if out.is_empty() {
        return Err(MatchError::EmptyLibrary);
    }
    Ok(out)
}
