//! One servo for any camera: images in, the paper's camera twist out.
//!
//! [`Servo`] owns a front end (the dots, tracked points, ESM or inverse compositional,
//! behind [`FrontEnd`]) and the pipeline of [`VisualServo`] (homography to the reference
//! image F*, the error signals against the desired images, the law, eq. 15 and the
//! reconstruction). It knows nothing of a renderer, a robot or a clock: each call of
//! [`Servo::update`] hands it one camera image, the time it was taken and, optionally, the
//! camera twist the robot realised since the previous image. The simulator's `replay`, the
//! Python package and a real robot all call the same method.
//!
//! Conventions (see `docs/conventions.md`, "The servo"):
//! - the image is the camera's own picture, W × H as the intrinsics say, distorted by the
//!   lens when there is one: the servo undistorts what its front end measures with the
//!   believed intrinsics and lens;
//! - the twist out is the camera's (v_c, ω_c) in the current camera frame F (optical: z
//!   forward, x right, y down), m/s and rad/s, to be held until the next image;
//! - the realised twist in is in the same frame and units, at the image's instant. The
//!   estimator integrates it between images (trapezoid rule) unless the caller gives the
//!   exact integral ([`RealisedMotion`]); without it the servo assumes the arm realised
//!   the last command, which biases ẑ₁* when the arm lags or saturates (eq. 15 then fits
//!   the command instead of the motion).

mod builder;
mod image_in;
mod setup;

use std::fmt;

use image::RgbaImage;

use crate::camera::{Distortion, Intrinsics};
use crate::control::{Observation, RealisedMotion, ServoError, ServoOutput, VisualServo};
use crate::features::front_end::{FrontEnd, Measurement, Quality, TrackError};
use crate::geometry::Twist;
use crate::na::{Matrix3, Point2, Vector3};

pub use builder::{BuildError, DesiredImages, ServoBuilder, TargetInReference};
pub use image_in::{image_from_bytes, ImageError};
pub use setup::{picture_config, picture_front_end, servo_config, smoother_half_window};

/// What a [`Servo`] is built from once its pipeline exists: the front end (built on the
/// reference image and in the state the next image should find it), the pipeline with its
/// reference and desired images, the lens the controller believes in, and the nominal
/// camera period.
pub struct ServoParts {
    /// The front end measuring each image against F*.
    pub front_end: Box<dyn FrontEnd>,
    /// Homography, signals, law, estimator and reconstruction.
    pub pipeline: VisualServo,
    /// The intrinsics the controller believes (the image size included).
    pub believed: Intrinsics,
    /// The lens the controller believes: measured pixels are undistorted through it.
    pub lens: Distortion,
    /// The nominal time between images, seconds: eq. 15 is integrated over it after each
    /// image (the next image's time is not known yet).
    pub frame_dt: f64,
}

/// One camera image run through the servo: the command and what the pipeline computed.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoCommand {
    /// The image's time, seconds.
    pub t: f64,
    /// The front end's statistics for this image.
    pub quality: Quality,
    /// Everything the pipeline produced (the twist, e_v, e_ω, ẑ₁*, the homography, the
    /// reconstruction).
    pub output: ServoOutput,
}

impl ServoCommand {
    /// The commanded camera twist (v_c, ω_c), in F, m/s and rad/s.
    pub fn twist(&self) -> Twist {
        self.output.command
    }

    /// e_v = p_e − p_ed (pixels, pixels, log depth ratio).
    pub fn e_v(&self) -> Vector3<f64> {
        self.output.errors.e_v
    }

    /// e_ω = Θ − Θ_d, radians.
    pub fn e_omega(&self) -> Vector3<f64> {
        self.output.errors.e_omega
    }

    /// ẑ₁*, the depth the command used, metres.
    pub fn depth_estimate(&self) -> f64 {
        self.output.depth_estimate
    }

    /// The projective homography G (p ∝ G p*), unit Frobenius norm.
    pub fn homography(&self) -> Matrix3<f64> {
        self.output.measurement.projective.g
    }

    /// R, mapping F* coordinates into F.
    pub fn rotation(&self) -> Matrix3<f64> {
        *self.output.measurement.solution.rotation.matrix()
    }

    /// x_f / d*, F*'s origin seen from F over the plane's distance.
    pub fn x_f_over_d(&self) -> Vector3<f64> {
        self.output.measurement.solution.t_over_d
    }

    /// n*, the plane's unit normal in F*, as the pipeline used it.
    pub fn normal(&self) -> Option<Vector3<f64>> {
        self.output.measurement.solution.normal
    }

    /// The reconstructed points in F*, metres: the law's features, then a picture's
    /// tracked inliers.
    pub fn reconstructed_points(&self) -> Vec<Vector3<f64>> {
        let mut points = self.output.reconstruction.points_reference.clone();
        if let Some(tracked) = &self.output.tracked {
            points.extend(tracked.points_reference.iter().copied());
        }
        points
    }
}

/// Why the servo gave no command for an image. Every variant but [`ServoRefusal::Pipeline`]
/// leaves the servo as it was (the realised motion of a refused frame is carried into the
/// next image's interval), so the caller goes on with the next image.
#[derive(Debug, thiserror::Error)]
pub enum ServoRefusal {
    /// The image does not fit the servo (size, emptiness).
    #[error(transparent)]
    Image(#[from] ImageError),
    /// A value handed in is not usable.
    #[error("{what} = {value} is not usable: {why}")]
    Input {
        /// Which input.
        what: &'static str,
        /// Its value, as text.
        value: String,
        /// What it should be.
        why: &'static str,
    },
    /// The front end could not measure this image (lost track, too few points, diverged).
    #[error("{front_end}: {source}")]
    Frame {
        /// The front end's name.
        front_end: &'static str,
        /// What it reported.
        #[source]
        source: TrackError,
    },
    /// A measured pixel lies where the believed lens cannot be inverted.
    #[error("the pixel ({:.1}, {:.1}) cannot be undistorted with the believed lens", pixel.x, pixel.y)]
    NotUndistortable {
        /// The measured pixel.
        pixel: Point2<f64>,
    },
    /// The homography, the signals or the law failed on a measured image.
    #[error(transparent)]
    Pipeline(ServoError),
    /// The servo was built without a front end (or lent it out), so it takes
    /// measurements ([`Servo::step`]), not images.
    #[error("this servo has no front end to measure images with: hand it measurements")]
    NoFrontEnd,
}

impl ServoRefusal {
    /// Whether this is a frame the front end (or the homography's inlier check) refused,
    /// after which the servo simply goes on.
    pub fn is_frame(&self) -> bool {
        matches!(
            self,
            ServoRefusal::Frame { .. } | ServoRefusal::NotUndistortable { .. }
        )
    }
}

/// The homography-based servo: see the module documentation.
pub struct Servo {
    /// The front end measuring images; `None` for a servo handed measurements instead
    /// ([`Servo::without_front_end`]), or while the front end is lent out
    /// ([`Servo::take_front_end`]).
    front_end: Option<Box<dyn FrontEnd>>,
    pipeline: VisualServo,
    believed: Intrinsics,
    lens: Distortion,
    frame_dt: f64,
    /// The realised motion of refused frames, carried into the next processed interval.
    carried: Twist,
    /// The previous image's time and the realised twist then.
    previous: Option<(f64, Twist)>,
    /// The last command (what the arm is assumed to realise when no twist is given).
    last_command: Twist,
}

impl fmt::Debug for Servo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Servo")
            .field("front_end", &self.front_end_name())
            .field("frame_dt", &self.frame_dt)
            .field("depth_estimate", &self.depth_estimate())
            .finish_non_exhaustive()
    }
}

impl Servo {
    /// The servo of `parts`; refuses a non-positive or non-finite camera period.
    pub fn new(parts: ServoParts) -> Result<Self, ServoRefusal> {
        let mut servo =
            Self::without_front_end(parts.pipeline, parts.believed, parts.lens, parts.frame_dt)?;
        servo.front_end = Some(parts.front_end);
        Ok(servo)
    }

    /// A servo without a front end, handed measurements already made ([`Servo::step`]):
    /// a tracker of the caller's own, or a simulated camera that projects its points.
    /// [`Servo::update`] refuses images until one is given ([`Servo::set_front_end`]).
    pub fn without_front_end(
        pipeline: VisualServo,
        believed: Intrinsics,
        lens: Distortion,
        frame_dt: f64,
    ) -> Result<Self, ServoRefusal> {
        if !(frame_dt.is_finite() && frame_dt > 0.0) {
            return Err(ServoRefusal::Input {
                what: "the camera period",
                value: frame_dt.to_string(),
                why: "it must be a positive number of seconds",
            });
        }
        Ok(Self {
            front_end: None,
            pipeline,
            believed,
            lens,
            frame_dt,
            carried: Twist::zero(),
            previous: None,
            last_command: Twist::zero(),
        })
    }

    /// The front end's name ("dots", "points", "esm", "inverse-compositional"), or
    /// "none" without one.
    pub fn front_end_name(&self) -> &'static str {
        self.front_end.as_ref().map_or("none", |f| f.name())
    }

    /// The front end, to measure an image a camera drew for it (the simulator's camera
    /// draws the regions it asks for); `None` without one.
    pub fn front_end_mut(&mut self) -> Option<&mut (dyn FrontEnd + 'static)> {
        self.front_end.as_deref_mut()
    }

    /// The front end taken out (to measure on another thread, say); the servo refuses
    /// images until it is given back with [`Servo::set_front_end`].
    pub fn take_front_end(&mut self) -> Option<Box<dyn FrontEnd>> {
        self.front_end.take()
    }

    /// Measure the images from now on with `front_end`.
    pub fn set_front_end(&mut self, front_end: Box<dyn FrontEnd>) {
        self.front_end = Some(front_end);
    }

    /// An image that gave no measurement (the camera dropped it, or a tracker of the
    /// caller's own lost the target): its realised motion is carried into the next
    /// processed image's interval, as for a refused frame, since eq. 15 integrates
    /// between the images the estimator sees.
    pub fn carry_over(&mut self, realised: &RealisedMotion) {
        self.carry(realised);
    }

    /// The pipeline (its estimator, trajectory and reference pixels).
    pub fn pipeline(&self) -> &VisualServo {
        &self.pipeline
    }

    /// ẑ₁* now, metres.
    pub fn depth_estimate(&self) -> f64 {
        self.pipeline.estimator().depth_estimate()
    }

    /// The image size the servo takes, pixels.
    pub fn image_size(&self) -> (u32, u32) {
        (self.believed.width, self.believed.height)
    }

    /// The nominal camera period, seconds.
    pub fn frame_dt(&self) -> f64 {
        self.frame_dt
    }

    /// The regions of the next image the front end reads first (`None`: all of it).
    pub fn regions(&self) -> Option<Vec<[u32; 4]>> {
        let (w, h) = self.image_size();
        self.front_end.as_ref()?.regions(w, h)
    }

    /// One camera image taken at `t` (seconds, increasing), with the camera twist realised
    /// at `t` (in F) or `None` for the last command: the command for the next interval, or
    /// why there is none. The realised motion between images is integrated by the
    /// trapezoid rule; [`Servo::update_with_motion`] takes the exact integral.
    pub fn update(
        &mut self,
        image: &RgbaImage,
        t: f64,
        realised: Option<Twist>,
    ) -> Result<ServoCommand, ServoRefusal> {
        let motion = self.motion_at(t, realised)?;
        self.update_with_motion(image, t, motion)
    }

    /// [`Servo::update`] with the realised motion given whole: the twist at `t` and its
    /// integral since the previous image (as a simulator or a robot's odometry has it).
    pub fn update_with_motion(
        &mut self,
        image: &RgbaImage,
        t: f64,
        realised: RealisedMotion,
    ) -> Result<ServoCommand, ServoRefusal> {
        self.check_time(t)?;
        check_twist("the realised twist", &realised.twist)?;
        check_twist("the realised twist's integral", &realised.twist_integral)?;
        image_in::check_size(image, self.image_size())?;
        self.previous = Some((t, realised.twist));
        let measured = self.measure(image);
        let measurement = match measured {
            Ok(m) => m,
            Err(refusal) => {
                self.carry(&realised);
                return Err(refusal);
            }
        };
        let quality = measurement.quality;
        let observation = self.observation_of(measurement);
        self.step(t, &observation, realised)
            .map(|output| ServoCommand { t, quality, output })
    }

    /// The pipeline on an observation already measured (and undistorted), with the
    /// realised motion since the previous one: the simulator's entry when its own camera
    /// measures. Refused frames carry their motion as [`Servo::update`] does.
    pub fn step(
        &mut self,
        t: f64,
        observation: &Observation,
        realised: RealisedMotion,
    ) -> Result<ServoOutput, ServoRefusal> {
        let mut with_carried = realised;
        with_carried.twist_integral.v += self.carried.v;
        with_carried.twist_integral.w += self.carried.w;
        match self
            .pipeline
            .step_observed(t, observation, &with_carried, self.frame_dt)
        {
            Ok(out) => {
                self.carried = Twist::zero();
                self.last_command = out.command;
                Ok(out)
            }
            Err(ServoError::Tracking(source)) => {
                self.carry(&realised);
                Err(ServoRefusal::Frame {
                    front_end: "the homography's inliers",
                    source,
                })
            }
            Err(e) => {
                self.carry(&realised);
                Err(ServoRefusal::Pipeline(e))
            }
        }
    }

    /// The realised motion for an image at `t`: the twist given (or the last command) and
    /// its trapezoid integral since the previous image (none before the first).
    fn motion_at(&self, t: f64, realised: Option<Twist>) -> Result<RealisedMotion, ServoRefusal> {
        self.check_time(t)?;
        let twist = realised.unwrap_or(self.last_command);
        check_twist("the realised twist", &twist)?;
        let twist_integral = match (self.previous, realised) {
            (None, _) => Twist::zero(),
            (Some((t0, _)), None) => scaled(&twist, t - t0),
            (Some((t0, before)), Some(now)) => {
                let half = 0.5 * (t - t0);
                Twist {
                    v: (before.v + now.v) * half,
                    w: (before.w + now.w) * half,
                }
            }
        };
        Ok(RealisedMotion {
            twist,
            twist_integral,
        })
    }

    /// Refuses a time that is not finite or does not come after the previous image's.
    fn check_time(&self, t: f64) -> Result<(), ServoRefusal> {
        let after = self.previous.is_none_or(|(t0, _)| t > t0);
        if t.is_finite() && after {
            return Ok(());
        }
        Err(ServoRefusal::Input {
            what: "the image's time t",
            value: match self.previous {
                Some((t0, _)) => format!("{t} (the previous image's was {t0})"),
                None => t.to_string(),
            },
            why: "times must be finite and increase from image to image",
        })
    }

    /// The front end's measurement of `image`, its pixels undistorted.
    fn measure(&mut self, image: &RgbaImage) -> Result<Measurement, ServoRefusal> {
        let front_end = self.front_end.as_mut().ok_or(ServoRefusal::NoFrontEnd)?;
        let measured = front_end
            .track_rgba(image, None)
            .map_err(|source| ServoRefusal::Frame {
                front_end: front_end.name(),
                source,
            })?;
        undistort_measurement(measured, &self.believed, &self.lens)
            .map_err(|(_, pixel)| ServoRefusal::NotUndistortable { pixel })
    }

    /// The pipeline's observation of a measurement: a picture's correspondences, or the
    /// dots' pixels by id.
    fn observation_of(&self, m: Measurement) -> Observation {
        match self.pipeline.is_picture() {
            true => Observation::Picture(m),
            false => Observation::Dots(m.current),
        }
    }

    /// Add a refused frame's motion to what the next processed interval carries.
    fn carry(&mut self, realised: &RealisedMotion) {
        self.carried.v += realised.twist_integral.v;
        self.carried.w += realised.twist_integral.w;
    }
}

fn scaled(t: &Twist, k: f64) -> Twist {
    Twist {
        v: t.v * k,
        w: t.w * k,
    }
}

/// Refuses a twist with a NaN or infinite component, naming it.
fn check_twist(what: &'static str, t: &Twist) -> Result<(), ServoRefusal> {
    if t.v.iter().chain(t.w.iter()).all(|x| x.is_finite()) {
        return Ok(());
    }
    Err(ServoRefusal::Input {
        what,
        value: format!("{:?}", t.to_array()),
        why: "every component must be finite (m/s, rad/s)",
    })
}

/// Pixels undistorted with the believed intrinsics and lens: p = A undistort(A⁻¹ p_d), or
/// the first pixel that cannot be. The identity for a zero lens.
pub fn undistort_pixels(
    pixels: &[Point2<f64>],
    believed: &Intrinsics,
    lens: &Distortion,
) -> Result<Vec<Point2<f64>>, (usize, Point2<f64>)> {
    pixels
        .iter()
        .enumerate()
        .map(|(i, p)| believed.undistort_pixel(p, lens).ok_or((i, *p)))
        .collect()
}

/// A measurement with both sides of its correspondences undistorted (a front end tracks
/// the distorted images and hands out distorted pixels; the pipeline re-estimates G from
/// the undistorted correspondences, which for a direct tracker warping through the same
/// lens gives back its own G of ideal pixels). Unchanged for a zero lens; else the index
/// (in its list) and the pixel of the first that cannot be undistorted.
pub fn undistort_measurement(
    mut m: Measurement,
    believed: &Intrinsics,
    lens: &Distortion,
) -> Result<Measurement, (usize, Point2<f64>)> {
    if lens.is_zero() {
        return Ok(m);
    }
    m.reference = undistort_pixels(&m.reference, believed, lens)?;
    m.current = undistort_pixels(&m.current, believed, lens)?;
    m.homography = None;
    Ok(m)
}
