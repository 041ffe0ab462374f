//! Dot detection, sub-pixel centroids, identity and ROI tracking (issue 5).
