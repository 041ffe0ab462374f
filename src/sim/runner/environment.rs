//! The process environment a run renders best in, set once by a front end (the CLI, the
//! Python package) before its first run.

use crate::scenario::Scenario;

/// Give Mesa a private runtime folder when the environment has none (it complains on
/// stderr otherwise, even on runs that succeed).
pub fn ensure_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("homography-servo-runtime-{user}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    let private = std::fs::metadata(&dir)
        .is_ok_and(|m| m.is_dir() && m.permissions().mode() & 0o777 == 0o700);
    if private {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

/// On a CPU rasteriser (llvmpipe) the camera draws only the tracked windows of a frame, a
/// few thousand pixels, and handing them to rasteriser threads costs more than it saves:
/// with `LP_NUM_THREADS` unset, images up to one megapixel are drawn on the calling thread
/// (measured: the default scenario 18.5× → 20× real time on 2 cores). Set
/// `LP_NUM_THREADS` to override; GPUs ignore it.
pub fn prefer_inline_rasteriser(s: &Scenario) {
    let pixels = s.camera.width as u64 * s.camera.height as u64;
    if std::env::var_os("LP_NUM_THREADS").is_none() && pixels <= 1_000_000 {
        std::env::set_var("LP_NUM_THREADS", "0");
    }
}
