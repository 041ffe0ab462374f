//! The outside view: a third-person camera on the arm, the camera in hand (a marker box)
//! and the target. Its viewpoint is `output.outside_view` when the scenario gives one, else
//! framed so that the arm's link origins and meshes, the camera and the target plane all lie
//! in the picture.

use std::sync::Arc;

use crate::camera::Intrinsics;
use crate::mesh::TriMesh;
use crate::na::{Isometry3, Point3, Vector3};
use crate::pattern::Target;
use crate::render::{look_at, MeshDraw, Renderer};
use crate::robot::{Arm, VisualInstance};
use crate::scenario::Scenario;

use super::RunError;

/// Direction from the framed centre towards the eye: beside the arm (world −y), a little
/// behind it (−x) and above, so the arm is seen from the side with the target before it.
const VIEW_DIRECTION: [f64; 3] = [-0.6, -1.6, 0.7];
/// Share of the sine of the narrower half field of view that the framed sphere may take.
const FILL: f64 = 0.9;
/// Smallest radius framed, metres: a lone point still gets a view of its surroundings.
const MIN_RADIUS_M: f64 = 0.05;
/// Focal length of the outside camera at most, pixels (a wider view than the camera's).
const MAX_FOCAL_PX: f64 = 700.0;
/// Full side lengths of the box drawn where the camera in hand is, metres.
const MARKER_SIZE_M: [f64; 3] = [0.03, 0.03, 0.06];

/// Where an outside view is taken from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutsideView {
    /// Intrinsics of the outside camera ([`outside_intrinsics`]).
    pub intrinsics: Intrinsics,
    /// Optical-frame pose of the outside camera in the world (z forward, world z up in the
    /// picture).
    pub pose: Isometry3<f64>,
}

/// The arm as an outside view draws and frames it.
#[derive(Debug, Clone)]
pub struct ArmSnapshot {
    /// Every visual at its world pose (drawn in the outside view; in the camera view those
    /// off the camera's own body).
    pub visuals: Vec<VisualInstance>,
    /// World positions of every link's origin.
    pub link_origins: Vec<Point3<f64>>,
}

impl ArmSnapshot {
    /// The arm at its current physics pose.
    pub fn of(arm: &Arm) -> Self {
        Self {
            visuals: arm.visuals(),
            link_origins: arm
                .link_poses()
                .iter()
                .map(|(_, p)| Point3::from(p.translation.vector))
                .collect(),
        }
    }
}

/// The outside camera for a scenario camera: the same image size, the principal point at
/// the image centre, focal length `min(fx, 700 px)`.
pub fn outside_intrinsics(camera: &Intrinsics) -> Intrinsics {
    Intrinsics::centered(camera.fx.min(MAX_FOCAL_PX), camera.width, camera.height)
}

/// The points an outside view must show: the corners of the target plane, each arm
/// snapshot's link origins and the corners of its meshes' bounding boxes, and the corners
/// of the camera marker at each of `camera_poses`.
pub fn scene_points(
    target: &Target,
    arms: &[&ArmSnapshot],
    camera_poses: &[Isometry3<f64>],
) -> Vec<Point3<f64>> {
    let h = 0.5 * target.plane_side_m();
    let mut pts: Vec<Point3<f64>> = box_corners([-h, -h, 0.0], [h, h, 0.0])
        .map(|c| target.pose * c)
        .collect();
    for arm in arms {
        pts.extend(arm.link_origins.iter().copied());
        for v in &arm.visuals {
            pts.extend(visual_corners(v));
        }
    }
    let m = MARKER_SIZE_M.map(|s| 0.5 * s);
    for pose in camera_poses {
        pts.extend(box_corners([-m[0], -m[1], -m[2]], m).map(|c| pose * c));
    }
    pts
}

/// The world corners of a visual's bounding box (its mesh's box, scaled, at its pose).
fn visual_corners(v: &VisualInstance) -> Vec<Point3<f64>> {
    let Some((lo, hi)) = mesh_bounds(&v.mesh) else {
        return vec![Point3::from(v.world_pose.translation.vector)];
    };
    let s = v.scale;
    let scaled = |p: [f64; 3]| [p[0] * s[0], p[1] * s[1], p[2] * s[2]];
    box_corners(scaled(lo), scaled(hi))
        .map(|c| v.world_pose * c)
        .collect()
}

/// Smallest and largest finite vertex coordinates of a mesh; `None` without vertices.
fn mesh_bounds(mesh: &TriMesh) -> Option<([f64; 3], [f64; 3])> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in mesh
        .positions
        .iter()
        .filter(|p| p.iter().all(|x| x.is_finite()))
    {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
            hi[k] = hi[k].max(p[k] as f64);
        }
    }
    (lo[0] <= hi[0]).then_some((lo, hi))
}

/// The eight corners of the axis-aligned box from `lo` to `hi`.
fn box_corners(lo: [f64; 3], hi: [f64; 3]) -> impl Iterator<Item = Point3<f64>> {
    (0..8).map(move |k| {
        let pick = |axis: usize| {
            if k & (1 << axis) == 0 {
                lo[axis]
            } else {
                hi[axis]
            }
        };
        Point3::new(pick(0), pick(1), pick(2))
    })
}

/// The default framing of `points` for the outside camera `intr`: (eye, look-at point).
///
/// The look-at point is the centre `c` of the points' bounding box and `r` the largest
/// distance of a point from it (at least 0.05 m). The eye is on `VIEW_DIRECTION` from
/// `c` at `d = r / (0.9 sin θ)`, θ the narrower half field of view (to the nearest image
/// border). The sphere of radius `r` about `c` is then seen under the half angle
/// `asin(0.9 sin θ) < θ`: it, and so every point, lies inside the picture. `None` when
/// no point is finite.
pub fn framed_view(
    points: &[Point3<f64>],
    intr: &Intrinsics,
) -> Option<(Point3<f64>, Point3<f64>)> {
    let finite: Vec<&Point3<f64>> = points
        .iter()
        .filter(|p| p.coords.iter().all(|x| x.is_finite()))
        .collect();
    let first = finite.first()?;
    let (lo, hi) = finite
        .iter()
        .fold((first.coords, first.coords), |(lo, hi), p| {
            (lo.inf(&p.coords), hi.sup(&p.coords))
        });
    let centre = Point3::from((lo + hi) * 0.5);
    let r = finite
        .iter()
        .map(|p| (*p - centre).norm())
        .fold(MIN_RADIUS_M, f64::max);
    let half_u = (intr.u0 + 0.5).min(intr.width as f64 - 0.5 - intr.u0) / intr.fx;
    let half_v = (intr.v0 + 0.5).min(intr.height as f64 - 0.5 - intr.v0) / intr.fy;
    let theta = half_u.min(half_v).atan();
    if !(theta > 0.0) {
        return None;
    }
    let d = r / (FILL * theta.sin());
    let eye = centre + Vector3::from(VIEW_DIRECTION).normalize() * d;
    Some((eye, centre))
}

/// The outside view of a scenario for the scene `points` ([`scene_points`]):
/// `output.outside_view` when given, else [`framed_view`].
pub fn outside_view_of(
    s: &Scenario,
    camera: &Intrinsics,
    points: &[Point3<f64>],
) -> Result<OutsideView, RunError> {
    let intrinsics = outside_intrinsics(camera);
    let (eye, centre) = match &s.output.outside_view {
        Some(v) => (Point3::from(v.eye), Point3::from(v.look_at)),
        None => framed_view(points, &intrinsics).ok_or(RunError::Incomplete {
            section: "output.outside_view",
            why: "unset, and the scene has no finite point to frame",
        })?,
    };
    Ok(OutsideView {
        intrinsics,
        pose: look_at(eye, centre, Vector3::z())?,
    })
}

/// Render the outside view: the target, the ground, the arm's `visuals`, a marker box at
/// `camera_pose` and the camera's frustum (its field of view for `camera`, to
/// [`FRUSTUM_DEPTH_M`]).
pub(super) fn render_outside_view(
    renderer: &mut Renderer,
    view: &OutsideView,
    visuals: &[VisualInstance],
    (camera_pose, camera): (&Isometry3<f64>, &Intrinsics),
) -> Result<image::RgbaImage, RunError> {
    let marker = Arc::new(crate::robot::primitives::box_mesh(MARKER_SIZE_M));
    let edge = Arc::new(crate::robot::primitives::box_mesh([1.0; 3]));
    let mut draws: Vec<MeshDraw<'_>> = visuals.iter().map(MeshDraw::from).collect();
    draws.push(MeshDraw {
        mesh: &marker,
        world_pose: *camera_pose,
        scale: [1.0; 3],
        color: [0.9, 0.3, 0.1, 1.0],
    });
    for (pose, length) in frustum_edges(camera_pose, camera) {
        draws.push(MeshDraw {
            mesh: &edge,
            world_pose: pose,
            scale: [FRUSTUM_EDGE_M, FRUSTUM_EDGE_M, length],
            color: [0.9, 0.3, 0.1, 1.0],
        });
    }
    Ok(renderer.render_outside(&view.intrinsics, &view.pose, &draws)?)
}

/// Depth of the drawn frustum's far rectangle in front of the camera, metres.
const FRUSTUM_DEPTH_M: f64 = 0.15;
/// Thickness of the frustum's edges, metres.
const FRUSTUM_EDGE_M: f64 = 0.003;

/// The eight edges of the camera's frustum (apex to the four image corners at
/// [`FRUSTUM_DEPTH_M`], and the far rectangle): for each, the pose of a box whose z axis
/// runs along the edge (centred on it) and the edge's length.
fn frustum_edges(camera_pose: &Isometry3<f64>, camera: &Intrinsics) -> Vec<(Isometry3<f64>, f64)> {
    let corner = |u: f64, v: f64| {
        let m = camera.normalized_of_pixel(&crate::na::Point2::new(u, v));
        Point3::from(m * FRUSTUM_DEPTH_M)
    };
    let (w, h) = (camera.width as f64 - 0.5, camera.height as f64 - 0.5);
    let far = [
        corner(-0.5, -0.5),
        corner(w, -0.5),
        corner(w, h),
        corner(-0.5, h),
    ];
    let apex = Point3::origin();
    let mut segments: Vec<(Point3<f64>, Point3<f64>)> = far.iter().map(|c| (apex, *c)).collect();
    segments.extend((0..4).map(|k| (far[k], far[(k + 1) % 4])));
    segments
        .into_iter()
        .filter_map(|(a, b)| {
            let d = b - a;
            let rot = crate::na::UnitQuaternion::rotation_between(&Vector3::z(), &d)?;
            let mid = crate::na::Translation3::from((a.coords + b.coords) * 0.5);
            Some((camera_pose * Isometry3::from_parts(mid, rot), d.norm()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framed_points_project_inside_the_image_and_fill_it() {
        let intr = outside_intrinsics(&Intrinsics::centered(800.0, 640, 480));
        // A long thin cloud and a compact one, off the origin.
        for (pts, min_fill) in [
            (
                vec![Point3::new(-1.0, 0.2, 0.0), Point3::new(1.5, 0.3, 2.0)],
                0.3,
            ),
            (
                box_corners([0.3, -0.1, 0.2], [0.5, 0.1, 0.4]).collect::<Vec<_>>(),
                0.3,
            ),
        ] {
            let (eye, centre) = framed_view(&pts, &intr).unwrap();
            let pose = look_at(eye, centre, Vector3::z()).unwrap();
            let px: Vec<_> = pts
                .iter()
                .map(|p| intr.project_world(&pose, p).expect("in front"))
                .collect();
            assert!(px.iter().all(|p| intr.contains(p, 0.0)), "{px:?}");
            let span = |f: fn(&crate::na::Point2<f64>) -> f64| {
                let v: Vec<f64> = px.iter().map(f).collect();
                v.iter().cloned().fold(f64::MIN, f64::max)
                    - v.iter().cloned().fold(f64::MAX, f64::min)
            };
            let fill = (span(|p| p.x) / 640.0).max(span(|p| p.y) / 480.0);
            assert!(fill > min_fill, "the framing wastes the picture: {fill}");
        }
        assert!(framed_view(&[Point3::new(f64::NAN, 0.0, 0.0)], &intr).is_none());
    }
}
