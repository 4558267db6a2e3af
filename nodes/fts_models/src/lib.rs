//! fts_models (being written).
