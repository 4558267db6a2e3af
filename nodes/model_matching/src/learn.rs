//! Models learnt from range data taken under controlled conditions (placeholder, written next).
