//! The printed pattern of the planar target: its dots, their layout and colours, and its
//! texture; [`Target`] is the pattern placed in the world.
//!
//! # Geometry
//! The target frame is given by [`Target::pose`] (target frame in the world). The target is
//! the square plane `z = 0` of that frame, centred on its origin, of side
//! `size_m + 2 margin_m`. The printed face is the **+z side**: a camera sees the dots the
//! right way round when it looks along −z of the target frame (its optical axis against the
//! target normal). Seen from that side, x points right and y points up in the printed
//! texture.
//!
//! # Identity
//! The dots are dark on a light plane, and coloured: the colours keep the identity of every
//! dot under any in-plane rotation, while each colour stays dark in grey (so a grey
//! threshold still finds every dot). [`PatternKind::FourDots`] is the reference
//! set-up: four dots at the corners of a `size_m` square (dark red, dark green, dark blue and
//! black). [`PatternKind::Grid3x3`] has nine dots on a 3×3 grid (for estimators that want
//! N > 4): the four corners carry the four distinct colours (dark red, dark green, dark blue,
//! dark olive), the five others are black and get their identity from the corners.
//!
//! # Pictures
//! [`PatternKind::Picture`] prints a [`Picture`] (any PNG or JPEG) on the plane instead of
//! dots: the plane is the picture, `size_m` wide and `size_m · H/W` high (W × H its pixel
//! size), centred on the target origin, texture coordinates (u, v) = (0, 0) at its top-left
//! corner seen from the printed face (target (−w/2, +h/2)), u along target +x, v along
//! target −y ([`Target::target_of_uv`]). A picture has no dots; what the other rooms need of
//! it is here: its outline, its centre (the virtual feature point), the point of a texture
//! coordinate and back, and its colour at a plane point.

mod picture;

pub use picture::{
    kept_size, linear_to_srgb, resample, sample_linear, srgb_mip_chain, srgb_to_linear, Picture,
    MAX_PICTURE_PIXELS, MAX_PICTURE_SIDE, MIN_PICTURE_SIDE,
};

use crate::na::{Isometry3, Point2, Point3, Translation3, UnitQuaternion};
use image::{Rgba, RgbaImage};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Colour of the plane around the dots (sRGB-free linear 8-bit values, rendered unlit).
pub const PLANE_COLOR: [u8; 3] = [235, 235, 235];
/// Dark red: dot colour of the first corner.
pub const DARK_RED: [u8; 3] = [130, 20, 20];
/// Dark green.
pub const DARK_GREEN: [u8; 3] = [20, 100, 20];
/// Dark blue.
pub const DARK_BLUE: [u8; 3] = [20, 20, 140];
/// Dark olive (fourth corner of the 3×3 grid).
pub const DARK_OLIVE: [u8; 3] = [90, 90, 10];
/// Black (not quite 0, so the colour still has a measurable darkness profile).
pub const BLACK: [u8; 3] = [20, 20, 20];

/// The dot layouts the crate knows; also the scenario's `target.pattern` ("four-dots",
/// "grid3x3" or "picture").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PatternKind {
    /// Four dots at the corners of a square (ids counter-clockwise seen from the printed face,
    /// starting at the (−, −) corner).
    #[default]
    FourDots,
    /// Nine dots on a 3×3 grid, ids row by row from the (−x, +y) corner, x growing first.
    Grid3x3,
    /// A picture ([`Target::picture`]) covering the plane, no dots.
    Picture,
}

impl PatternKind {
    /// Number of dots (features) of the pattern (0 for a picture: its points are found in
    /// the images).
    pub fn feature_count(&self) -> usize {
        match self {
            PatternKind::FourDots => 4,
            PatternKind::Grid3x3 => 9,
            PatternKind::Picture => 0,
        }
    }
}

/// One dot of the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dot {
    /// Identity: 0 is the paper's feature 1.
    pub id: usize,
    /// Centre in the target plane (metres, target frame x and y).
    pub center_target: Point2<f64>,
    /// Radius in metres.
    pub radius: f64,
    /// Printed colour (dark in grey).
    pub color: [u8; 3],
}

/// Errors of the target description.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// A size is not finite or not positive, or the dots overlap the plane border.
    #[error("invalid target: {0}")]
    Invalid(String),
    /// The custom texture could not be read.
    #[error("cannot read the target texture {path}: {msg}")]
    Texture {
        /// The file that failed.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// A picture file could not be opened or read.
    #[error("cannot read the picture {path}")]
    PictureRead {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A picture file does not decode (corrupt, cut short, unsupported variant).
    #[error("the picture {path} does not decode")]
    PictureDecode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// A picture is too small to track.
    #[error(
        "the picture {path} is {width}x{height} pixels: too small, each side must be at \
         least {min} pixels"
    )]
    PictureTooSmall {
        /// The file.
        path: PathBuf,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The smallest side accepted.
        min: u32,
    },
    /// A picture declares more pixels than the decoder is allowed to allocate.
    #[error(
        "the picture {path} is {width}x{height} pixels: over the limit of {max_pixels} \
         pixels (refused before decoding; scale it down first)"
    )]
    PictureTooLarge {
        /// The file.
        path: PathBuf,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The most pixels accepted.
        max_pixels: u64,
    },
    /// The pattern is a picture but no picture was loaded.
    #[error("target.pattern = \"picture\" needs a picture (target.texture); {0}")]
    NoPicture(String),
}

/// Why the target is not wholly in view of a camera ([`Target::check_in_view`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotInView {
    /// The camera is on the unprinted side of the plane.
    #[error("the camera is behind the target plane (it faces target +z)")]
    BehindPlane,
    /// A dot centre is behind the camera.
    #[error("dot {0} is behind the camera")]
    BehindCamera(usize),
    /// The picture's centre (its virtual feature point) is behind the camera.
    #[error("the picture's centre is behind the camera")]
    CentreBehindCamera,
    /// The picture's centre projects outside the image.
    #[error(
        "the picture's centre projects to ({u:.1}, {v:.1}), outside the {width}x{height} image"
    )]
    CentreOutsideImage {
        /// Its pixel u.
        u: f64,
        /// Its pixel v.
        v: f64,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A dot centre projects outside the image.
    #[error("dot {dot} projects to ({u:.1}, {v:.1}), outside the {width}x{height} image")]
    OutsideImage {
        /// The dot.
        dot: usize,
        /// Its pixel u.
        u: f64,
        /// Its pixel v.
        v: f64,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
}

/// The planar target carrying the dots.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Pose of the target frame in the world; the plane is z = 0 of this frame and its
    /// printed face (the dots) looks along +z.
    pub pose: Isometry3<f64>,
    /// Side of the dot layout in metres (distance between the outer dot centres).
    pub size_m: f64,
    /// Radius of each dot in metres.
    pub dot_radius_m: f64,
    /// Width of the plain plane around the dot layout, metres (each side).
    pub margin_m: f64,
    /// The dot layout.
    pub pattern: PatternKind,
    /// Optional image printed on the plane instead of the generated one (it covers the whole
    /// plane, row 0 at +y); [`Target::dots`] still describes where the dots are. Dot
    /// patterns only (a picture carries its own file in [`Target::picture`]).
    pub texture_path: Option<PathBuf>,
    /// The picture of [`PatternKind::Picture`] (`size_m` is its width).
    pub picture: Option<Picture>,
}

impl Default for Target {
    /// The reference target: a 0.1 m square of four 10 mm-radius dots with a 5 cm
    /// margin, at the world origin, its printed face towards world +z.
    fn default() -> Self {
        Self {
            pose: Isometry3::identity(),
            size_m: 0.1,
            dot_radius_m: 0.01,
            margin_m: 0.05,
            pattern: PatternKind::FourDots,
            texture_path: None,
            picture: None,
        }
    }
}

impl Target {
    /// A default-sized target of the given pattern at `pose`.
    pub fn new(pose: Isometry3<f64>, pattern: PatternKind) -> Self {
        Self {
            pose,
            pattern,
            ..Self::default()
        }
    }

    /// A picture target: `picture` printed `width_m` wide (height by its aspect ratio),
    /// centred on the target frame's origin at `pose`.
    pub fn with_picture(pose: Isometry3<f64>, picture: Picture, width_m: f64) -> Self {
        Self {
            pose,
            size_m: width_m,
            pattern: PatternKind::Picture,
            picture: Some(picture),
            ..Self::default()
        }
    }

    /// Check sizes: finite, positive, dots inside the plane and not overlapping; a picture
    /// target needs its picture.
    pub fn validate(&self) -> Result<(), TargetError> {
        if self.pattern == PatternKind::Picture {
            return self.validate_picture();
        }
        let vals = [self.size_m, self.dot_radius_m, self.margin_m];
        if vals.iter().any(|v| !v.is_finite()) || self.size_m <= 0.0 || self.dot_radius_m <= 0.0 {
            return Err(TargetError::Invalid(format!(
                "size_m ({}) and dot_radius_m ({}) must be finite and positive",
                self.size_m, self.dot_radius_m
            )));
        }
        if self.margin_m < self.dot_radius_m {
            return Err(TargetError::Invalid(format!(
                "margin_m ({}) must be at least dot_radius_m ({}) so the dots lie on the plane",
                self.margin_m, self.dot_radius_m
            )));
        }
        let t = self.pose.translation.vector;
        let q = self.pose.rotation.coords;
        if !t.iter().chain(q.iter()).all(|v| v.is_finite()) {
            return Err(TargetError::Invalid("non-finite pose".into()));
        }
        Ok(())
    }

    fn validate_picture(&self) -> Result<(), TargetError> {
        if !(self.size_m.is_finite() && self.size_m > 0.0) {
            return Err(TargetError::Invalid(format!(
                "size_m ({}), the picture's width, must be finite and positive",
                self.size_m
            )));
        }
        if self.picture.is_none() {
            return Err(TargetError::NoPicture(
                "none was loaded (Picture::load)".into(),
            ));
        }
        let t = self.pose.translation.vector;
        let q = self.pose.rotation.coords;
        if !t.iter().chain(q.iter()).all(|v| v.is_finite()) {
            return Err(TargetError::Invalid("non-finite pose".into()));
        }
        Ok(())
    }

    /// Side of the whole plane (dot layout plus margins), metres; for a picture its longer
    /// side ([`Target::plane_extent_m`] gives both).
    pub fn plane_side_m(&self) -> f64 {
        let (w, h) = self.plane_extent_m();
        w.max(h)
    }

    /// Width (along target x) and height (along target y) of the printed plane, metres: the
    /// dot patterns' square `size_m + 2 margin_m`, or the picture's `size_m` × `size_m · H/W`.
    pub fn plane_extent_m(&self) -> (f64, f64) {
        match (&self.pattern, &self.picture) {
            (PatternKind::Picture, Some(p)) => (self.size_m, self.size_m * p.aspect()),
            (PatternKind::Picture, None) => (self.size_m, self.size_m),
            _ => {
                let side = self.size_m + 2.0 * self.margin_m;
                (side, side)
            }
        }
    }

    /// The picture printed on the plane ([`PatternKind::Picture`] only).
    pub fn picture(&self) -> Option<&Picture> {
        match self.pattern {
            PatternKind::Picture => self.picture.as_ref(),
            _ => None,
        }
    }

    /// The plane point (target frame, metres) of texture coordinates (u, v):
    /// x = (u − ½) w, y = (½ − v) h with (w, h) = [`Target::plane_extent_m`]. For every
    /// pattern, (u, v) spans the whole printed plane.
    pub fn target_of_uv(&self, uv: &Point2<f64>) -> Point2<f64> {
        let (w, h) = self.plane_extent_m();
        Point2::new((uv.x - 0.5) * w, (0.5 - uv.y) * h)
    }

    /// Texture coordinates of a plane point (target frame x, y): the inverse of
    /// [`Target::target_of_uv`]; outside [0, 1]² off the printed plane.
    pub fn uv_of_target(&self, xy: &Point2<f64>) -> Point2<f64> {
        let (w, h) = self.plane_extent_m();
        Point2::new(xy.x / w + 0.5, 0.5 - xy.y / h)
    }

    /// The world point of texture coordinates (u, v).
    pub fn world_of_uv(&self, uv: &Point2<f64>) -> Point3<f64> {
        let xy = self.target_of_uv(uv);
        self.pose.transform_point(&Point3::new(xy.x, xy.y, 0.0))
    }

    /// Texture coordinates of a world point, taken along the plane normal (the orthogonal
    /// projection onto the plane), with the point's signed height above the printed face
    /// (metres, 0 on the plane).
    pub fn uv_of_world(&self, p: &Point3<f64>) -> (Point2<f64>, f64) {
        let q = self.pose.inverse_transform_point(p);
        (self.uv_of_target(&Point2::new(q.x, q.y)), q.z)
    }

    /// The four corners of the printed plane in the target frame, in texture order:
    /// uv (0, 0), (1, 0), (1, 1), (0, 1), i.e. top-left, top-right, bottom-right,
    /// bottom-left seen from the printed face.
    pub fn outline_target(&self) -> [Point2<f64>; 4] {
        [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
            .map(|(u, v)| self.target_of_uv(&Point2::new(u, v)))
    }

    /// The four corners of the printed plane in the world, in the order of
    /// [`Target::outline_target`].
    pub fn outline_world(&self) -> [Point3<f64>; 4] {
        self.outline_target()
            .map(|c| self.pose.transform_point(&Point3::new(c.x, c.y, 0.0)))
    }

    /// The centre of the printed plane in the world (uv (½, ½), the target origin): a
    /// picture's virtual feature point.
    pub fn center_world(&self) -> Point3<f64> {
        Point3::from(self.pose.translation.vector)
    }

    /// The printed colour (8-bit sRGB as stored) at a plane point (target frame x, y):
    /// the picture bilinear in linear light, or for the dot patterns the dot's colour inside
    /// a dot and the plane's elsewhere; `None` off the printed plane.
    pub fn color_at(&self, xy: &Point2<f64>) -> Option<[u8; 3]> {
        let uv = self.uv_of_target(xy);
        if !(0.0..=1.0).contains(&uv.x) || !(0.0..=1.0).contains(&uv.y) {
            return None;
        }
        if let Some(p) = self.picture() {
            return p.color_at_uv(uv.x, uv.y);
        }
        let dot = self
            .dots()
            .into_iter()
            .find(|d| (d.center_target - xy).norm() <= d.radius);
        Some(dot.map_or(PLANE_COLOR, |d| d.color))
    }

    /// [`Target::color_at`] of a world point's orthogonal projection onto the plane.
    pub fn color_at_world(&self, p: &Point3<f64>) -> Option<[u8; 3]> {
        let q = self.pose.inverse_transform_point(p);
        self.color_at(&Point2::new(q.x, q.y))
    }

    /// Number of dots of the pattern (0 for a picture).
    pub fn dot_count(&self) -> usize {
        match self.pattern {
            PatternKind::FourDots => 4,
            PatternKind::Grid3x3 => 9,
            PatternKind::Picture => 0,
        }
    }

    /// The dots in id order (id 0 is the paper's feature 1); none for a picture.
    pub fn dots(&self) -> Vec<Dot> {
        let h = self.size_m / 2.0;
        let r = self.dot_radius_m;
        match self.pattern {
            PatternKind::Picture => Vec::new(),
            PatternKind::FourDots => {
                let c = [(-h, -h), (h, -h), (h, h), (-h, h)];
                let col = [DARK_RED, DARK_GREEN, DARK_BLUE, BLACK];
                (0..4)
                    .map(|id| Dot {
                        id,
                        center_target: Point2::new(c[id].0, c[id].1),
                        radius: r,
                        color: col[id],
                    })
                    .collect()
            }
            PatternKind::Grid3x3 => (0..9)
                .map(|id| {
                    let (row, col) = (id / 3, id % 3);
                    let color = match id {
                        0 => DARK_RED,
                        2 => DARK_GREEN,
                        8 => DARK_BLUE,
                        6 => DARK_OLIVE,
                        _ => BLACK,
                    };
                    Dot {
                        id,
                        center_target: Point2::new(-h + h * col as f64, h - h * row as f64),
                        radius: r,
                        color,
                    }
                })
                .collect(),
        }
    }

    /// Whether a camera with intrinsics `intr` at pose `t_wc` sees every dot centre (for a
    /// picture: its centre, the virtual feature point): on the printed side of the plane, in
    /// front of the camera, inside the image. The one visibility check of the crate
    /// (`check`, scenario validation and the runner use it).
    pub fn check_in_view(
        &self,
        intr: &crate::camera::Intrinsics,
        t_wc: &Isometry3<f64>,
    ) -> Result<(), NotInView> {
        let cam_in_target = self
            .pose
            .inverse_transform_point(&Point3::from(t_wc.translation.vector));
        if !(cam_in_target.z > 0.0) {
            return Err(NotInView::BehindPlane);
        }
        if self.pattern == PatternKind::Picture {
            return match intr.project_world(t_wc, &self.center_world()) {
                Some(p) if intr.contains(&p, 0.0) => Ok(()),
                Some(p) => Err(NotInView::CentreOutsideImage {
                    u: p.x,
                    v: p.y,
                    width: intr.width,
                    height: intr.height,
                }),
                None => Err(NotInView::CentreBehindCamera),
            };
        }
        for (dot, d) in self.dot_centers_world().iter().enumerate() {
            match intr.project_world(t_wc, d) {
                Some(p) if intr.contains(&p, 0.0) => {}
                Some(p) => {
                    return Err(NotInView::OutsideImage {
                        dot,
                        u: p.x,
                        v: p.y,
                        width: intr.width,
                        height: intr.height,
                    })
                }
                None => return Err(NotInView::BehindCamera(dot)),
            }
        }
        Ok(())
    }

    /// Dot centres in the world frame, in id order.
    pub fn dot_centers_world(&self) -> Vec<Point3<f64>> {
        self.dots()
            .iter()
            .map(|d| {
                self.pose
                    .transform_point(&Point3::new(d.center_target.x, d.center_target.y, 0.0))
            })
            .collect()
    }

    /// Unit normal of the printed face in the world (target +z).
    pub fn normal_world(&self) -> crate::na::Vector3<f64> {
        self.pose.rotation * crate::na::Vector3::z()
    }

    /// The generated texture of the whole plane at `px_per_m` texels per metre (at least
    /// 16 × 16 texels, at most 8192 on a side): light plane, dark coloured dots, each texel the
    /// area-weighted blend of plane and dot (anti-aliased, linear values). Texel (col, row)
    /// covers the plane square whose centre is x = −L/2 + (col + ½)/ppm, y = L/2 − (row + ½)/ppm.
    pub fn texture(&self, px_per_m: f64) -> RgbaImage {
        let side = self.plane_side_m();
        let ppm = if px_per_m.is_finite() && px_per_m > 0.0 {
            px_per_m
        } else {
            4000.0
        };
        let n = ((side * ppm).round() as i64).clamp(16, 8192) as u32;
        let texel = side / n as f64;
        let dots = self.dots();
        let mut img = RgbaImage::from_pixel(
            n,
            n,
            Rgba([PLANE_COLOR[0], PLANE_COLOR[1], PLANE_COLOR[2], 255]),
        );
        for d in &dots {
            // Only visit the texels near the dot.
            let to_col = |x: f64| (x + side / 2.0) / texel - 0.5;
            let to_row = |y: f64| (side / 2.0 - y) / texel - 0.5;
            let reach = d.radius + 2.0 * texel;
            let c0 = to_col(d.center_target.x - reach).floor().max(0.0) as u32;
            let c1 = (to_col(d.center_target.x + reach).ceil().max(0.0) as u32).min(n - 1);
            let r0 = to_row(d.center_target.y + reach).floor().max(0.0) as u32;
            let r1 = (to_row(d.center_target.y - reach).ceil().max(0.0) as u32).min(n - 1);
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let cov = disc_coverage(
                        -side / 2.0 + (col as f64 + 0.5) * texel,
                        side / 2.0 - (row as f64 + 0.5) * texel,
                        texel,
                        d,
                    );
                    if cov <= 0.0 {
                        continue;
                    }
                    let px = img.get_pixel_mut(col, row);
                    for k in 0..3 {
                        let v = px.0[k] as f64 * (1.0 - cov) + d.color[k] as f64 * cov;
                        px.0[k] = v.round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
        img
    }

    /// The plane image to print: the picture's pixels (sRGB) for a picture, else the custom
    /// texture when `texture_path` is set, else [`Target::texture`].
    pub fn load_texture(&self, px_per_m: f64) -> Result<RgbaImage, TargetError> {
        if self.pattern == PatternKind::Picture {
            return self
                .picture
                .as_ref()
                .map(|p| p.pixels().clone())
                .ok_or_else(|| TargetError::NoPicture("none was loaded (Picture::load)".into()));
        }
        match &self.texture_path {
            None => Ok(self.texture(px_per_m)),
            Some(p) => image::open(p)
                .map(|i| i.to_rgba8())
                .map_err(|e| TargetError::Texture {
                    path: p.clone(),
                    msg: e.to_string(),
                }),
        }
    }

    /// A target pose facing a camera: the target centre at `center` (world), its printed
    /// face towards `toward` (world point, e.g. a camera position).
    pub fn facing(center: Point3<f64>, toward: Point3<f64>) -> Option<Isometry3<f64>> {
        let n = toward - center;
        let rot = UnitQuaternion::rotation_between(&crate::na::Vector3::z(), &n).or_else(|| {
            (n.norm() > 0.0).then(|| {
                UnitQuaternion::from_axis_angle(&crate::na::Vector3::x_axis(), std::f64::consts::PI)
            })
        })?;
        Some(Isometry3::from_parts(
            Translation3::from(center.coords),
            rot,
        ))
    }
}

/// Fraction of the square texel of side `texel` centred at (x, y) covered by the dot
/// (4 × 4 supersampling near the edge, exact 0/1 away from it).
fn disc_coverage(x: f64, y: f64, texel: f64, d: &Dot) -> f64 {
    let dist = ((x - d.center_target.x).powi(2) + (y - d.center_target.y).powi(2)).sqrt();
    let half_diag = texel * std::f64::consts::FRAC_1_SQRT_2;
    if dist + half_diag <= d.radius {
        return 1.0;
    }
    if dist - half_diag >= d.radius {
        return 0.0;
    }
    let n = 4;
    let mut inside = 0;
    for i in 0..n {
        for j in 0..n {
            let sx = x + texel * ((i as f64 + 0.5) / n as f64 - 0.5);
            let sy = y + texel * ((j as f64 + 0.5) / n as f64 - 0.5);
            if (sx - d.center_target.x).powi(2) + (sy - d.center_target.y).powi(2)
                <= d.radius * d.radius
            {
                inside += 1;
            }
        }
    }
    inside as f64 / (n * n) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_view_behind_the_plane_behind_the_camera_and_outside_the_image() {
        use crate::camera::Intrinsics;
        use crate::na::{Translation3, UnitQuaternion, Vector3};
        let target = Target::default();
        let a = Intrinsics::centered(800.0, 640, 480);
        // 0.5 m along the target's +z, looking back at it (optical z = target −z).
        let facing = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let front = target.pose
            * crate::na::Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5), facing);
        assert_eq!(target.check_in_view(&a, &front), Ok(()));
        let behind_plane = target.pose
            * crate::na::Isometry3::from_parts(Translation3::new(0.0, 0.0, -0.5), facing);
        assert_eq!(
            target.check_in_view(&a, &behind_plane),
            Err(NotInView::BehindPlane)
        );
        let away = target.pose
            * crate::na::Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.5),
                UnitQuaternion::identity(),
            );
        assert!(matches!(
            target.check_in_view(&a, &away),
            Err(NotInView::BehindCamera(0))
        ));
        let narrow = Intrinsics::centered(8000.0, 640, 480);
        assert!(matches!(
            target.check_in_view(&narrow, &front),
            Err(NotInView::OutsideImage { .. })
        ));
    }

    #[test]
    fn four_dots_layout_and_colours_are_distinct() {
        let t = Target::default();
        let d = t.dots();
        assert_eq!(d.len(), 4);
        for (i, dot) in d.iter().enumerate() {
            assert_eq!(dot.id, i);
        }
        assert!((d[0].center_target - Point2::new(-0.05, -0.05)).norm() < 1e-15);
        assert!((d[2].center_target - Point2::new(0.05, 0.05)).norm() < 1e-15);
        for i in 0..4 {
            for j in i + 1..4 {
                assert_ne!(d[i].color, d[j].color);
            }
        }
        let w = t.dot_centers_world();
        assert!((w[1] - Point3::new(0.05, -0.05, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn grid_has_nine_dots_and_unique_corner_colours() {
        let t = Target::new(Isometry3::identity(), PatternKind::Grid3x3);
        let d = t.dots();
        assert_eq!(d.len(), 9);
        assert!((d[4].center_target - Point2::origin()).norm() < 1e-15);
        assert!((d[0].center_target - Point2::new(-0.05, 0.05)).norm() < 1e-15);
        let corners = [d[0].color, d[2].color, d[6].color, d[8].color];
        for i in 0..4 {
            assert_ne!(corners[i], BLACK);
            for j in i + 1..4 {
                assert_ne!(corners[i], corners[j]);
            }
        }
    }

    #[test]
    fn texture_darkness_is_centred_on_the_dots() {
        let t = Target::default();
        let ppm = 2000.0;
        let img = t.texture(ppm);
        let n = img.width() as f64;
        let side = t.plane_side_m();
        for d in t.dots() {
            // Darkness-weighted centroid around the dot must sit on its centre.
            let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for (col, row, p) in img.enumerate_pixels() {
                let x = -side / 2.0 + (col as f64 + 0.5) * side / n;
                let y = side / 2.0 - (row as f64 + 0.5) * side / n;
                if (x - d.center_target.x).abs() > 0.02 || (y - d.center_target.y).abs() > 0.02 {
                    continue;
                }
                let w = 235.0 - p.0[0] as f64 + 235.0 - p.0[1] as f64 + 235.0 - p.0[2] as f64;
                sw += w;
                sx += w * x;
                sy += w * y;
            }
            assert!(sw > 0.0);
            assert!((sx / sw - d.center_target.x).abs() < 1e-5);
            assert!((sy / sw - d.center_target.y).abs() < 1e-5);
        }
    }

    #[test]
    fn pattern_kind_serde_names() {
        let s = serde_json::to_string(&PatternKind::Grid3x3).unwrap();
        assert_eq!(s, "\"grid3x3\"");
        let p: PatternKind = serde_json::from_str("\"four-dots\"").unwrap();
        assert_eq!(p, PatternKind::FourDots);
    }

    #[test]
    fn validation_rejects_bad_sizes() {
        let mut t = Target::default();
        assert!(t.validate().is_ok());
        t.dot_radius_m = f64::NAN;
        assert!(t.validate().is_err());
        t.dot_radius_m = 0.01;
        t.margin_m = 0.001;
        assert!(t.validate().unwrap_err().to_string().contains("margin_m"));
    }
}
