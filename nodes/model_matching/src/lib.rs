//! model_matching (being written).
