//! Images handed to the servo: their shape checked against the intrinsics, and raw bytes
//! (grey, RGB or RGBA rows, as a numpy array or a camera driver delivers them) made into
//! the RGBA image the front ends read.

use image::RgbaImage;

/// Why an image cannot be handed to the servo.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    /// No pixels.
    #[error("the image is empty ({width}×{height} px)")]
    Empty {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// The image's size is not the camera's.
    #[error(
        "the image is {got_w}×{got_h} px, the camera's intrinsics are for {want_w}×{want_h} px"
    )]
    Size {
        /// Width received.
        got_w: u32,
        /// Height received.
        got_h: u32,
        /// Width of the intrinsics.
        want_w: u32,
        /// Height of the intrinsics.
        want_h: u32,
    },
    /// The bytes do not make the shape claimed.
    #[error("{channels} channels: an image is grey (1), RGB (3) or RGBA (4)")]
    Channels {
        /// The channel count given.
        channels: usize,
    },
    /// The buffer's length is not width × height × channels.
    #[error(
        "{len} bytes cannot be a {width}×{height} image of {channels} channels ({expected} bytes)"
    )]
    Length {
        /// Bytes given.
        len: usize,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Channels.
        channels: usize,
        /// Bytes expected.
        expected: usize,
    },
}

/// An RGBA image of `width` × `height` pixels from row-major bytes of `channels` channels
/// (1: grey, copied to R, G and B; 3: RGB; 4: RGBA), alpha opaque where none is given.
pub fn image_from_bytes(
    width: usize,
    height: usize,
    channels: usize,
    bytes: &[u8],
) -> Result<RgbaImage, ImageError> {
    if !matches!(channels, 1 | 3 | 4) {
        return Err(ImageError::Channels { channels });
    }
    if width == 0 || height == 0 {
        return Err(ImageError::Empty { width, height });
    }
    let expected = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(channels))
        .filter(|&n| n == bytes.len() && u32::try_from(width).is_ok())
        .filter(|_| u32::try_from(height).is_ok());
    let Some(_) = expected else {
        return Err(ImageError::Length {
            len: bytes.len(),
            width,
            height,
            channels,
            expected: width.saturating_mul(height).saturating_mul(channels),
        });
    };
    let rgba: Vec<u8> = match channels {
        1 => bytes.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        3 => bytes
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        _ => bytes.to_vec(),
    };
    // The length was checked above, so the buffer fits.
    RgbaImage::from_raw(width as u32, height as u32, rgba).ok_or(ImageError::Length {
        len: bytes.len(),
        width,
        height,
        channels,
        expected: width * height * channels,
    })
}

/// Refuses an empty image or one whose size is not `(width, height)`.
pub(super) fn check_size(
    image: &RgbaImage,
    (want_w, want_h): (u32, u32),
) -> Result<(), ImageError> {
    let (got_w, got_h) = image.dimensions();
    if got_w == 0 || got_h == 0 {
        return Err(ImageError::Empty {
            width: got_w as usize,
            height: got_h as usize,
        });
    }
    if (got_w, got_h) != (want_w, want_h) {
        return Err(ImageError::Size {
            got_w,
            got_h,
            want_w,
            want_h,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_rgb_and_rgba_bytes_make_the_same_pixels() {
        let grey = image_from_bytes(2, 1, 1, &[10, 200]).unwrap();
        assert_eq!(grey.get_pixel(1, 0).0, [200, 200, 200, 255]);
        let rgb = image_from_bytes(1, 2, 3, &[1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(rgb.get_pixel(0, 1).0, [4, 5, 6, 255]);
        let rgba = image_from_bytes(1, 1, 4, &[1, 2, 3, 4]).unwrap();
        assert_eq!(rgba.get_pixel(0, 0).0, [1, 2, 3, 4]);
    }

    #[test]
    fn bad_shapes_are_refused_naming_the_sizes() {
        let e = image_from_bytes(2, 2, 2, &[0; 8]).unwrap_err();
        assert!(e.to_string().contains("2 channels"), "{e}");
        let e = image_from_bytes(3, 2, 1, &[0; 5]).unwrap_err();
        assert!(
            e.to_string().contains("5 bytes") && e.to_string().contains("(6 bytes)"),
            "{e}"
        );
        let e = image_from_bytes(0, 2, 1, &[]).unwrap_err();
        assert!(matches!(e, ImageError::Empty { .. }), "{e}");
        let e = image_from_bytes(usize::MAX, 2, 4, &[0; 4]).unwrap_err();
        assert!(matches!(e, ImageError::Length { .. }), "{e}");
        let img = RgbaImage::new(4, 3);
        let e = check_size(&img, (640, 480)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the image is 4×3 px, the camera's intrinsics are for 640×480 px"
        );
        assert!(check_size(&img, (4, 3)).is_ok());
    }
}
