//! Off-screen wgpu renderer of the target and the arm (issue 5).
