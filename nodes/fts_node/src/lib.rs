//! fts_node (being written).
