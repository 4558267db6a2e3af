//! scanner_driver (being written).
