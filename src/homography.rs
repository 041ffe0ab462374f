//! Homography estimation, normalisation, decomposition and normal tracking (issue 2).
