//! The planar target: dot patterns and their texture (issue 5).
