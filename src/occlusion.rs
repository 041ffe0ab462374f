//! What stands between the camera and the target: which of the arm's visuals lie in the
//! camera's field of view, and which dots of the target they hide.
//!
//! Both feature sources use it. The rendered source draws the visuals in view into the
//! camera image (depth-tested), so a link in front of the lens covers dots the way it
//! would on a real camera, and names the links and dots when the detector then fails. The
//! ideal projection does not see a dot whose line of sight is blocked. Most frames have no
//! visual in view (the arm is behind its own camera), and the test costs a few
//! bounding-sphere checks there.
//!
//! The field of view is the pinhole frustum z ≥ near, x/z ∈ [x₋, x₊], y/z ∈ [y₋, y₊], where
//! the bounds are those of the image border's rays (through the lens, when there is one),
//! widened a little so the test never drops a visual that touches the picture. A visual is
//! out of view when its bounding sphere or all of its vertices lie outside one of the five
//! planes. A dot is hidden when a segment from the camera centre to its centre, or to one
//! of [`RIM_SAMPLES`] points on its rim, crosses a triangle of a visual in view.

use std::collections::HashMap;
use std::sync::Arc;

use crate::camera::{Distortion, Intrinsics};
use crate::mesh::TriMesh;
use crate::na::{Isometry3, Point2, Point3, Vector3};
use crate::pattern::Target;
use crate::robot::VisualInstance;

/// Points on each dot's rim tested besides its centre.
pub const RIM_SAMPLES: usize = 8;

/// Points on each circle of the fine test ([`Occlusion::hidden_dots_fine`]).
pub const FINE_RIM_SAMPLES: usize = 48;

/// Relative widening of the field-of-view bounds (keeps visuals that touch the border).
const FOV_MARGIN: f64 = 0.02;

/// A dot the camera cannot see whole, and the link in the way.
#[derive(Debug, Clone, PartialEq)]
pub struct HiddenDot {
    /// The dot's id (0 is the paper's feature 1).
    pub id: usize,
    /// The URDF link whose visual blocks the line of sight.
    pub link: String,
    /// True when the dot's centre is hidden, false when only part of its rim is.
    pub centre: bool,
}

/// A plane n·p = d of the field of view in the camera frame; inside is n·p ≤ d, |n| = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Plane {
    n: Vector3<f64>,
    d: f64,
}

impl Plane {
    fn new(n: Vector3<f64>, d: f64) -> Self {
        let len = n.norm();
        Self {
            n: n / len,
            d: d / len,
        }
    }

    fn distance(&self, p: &Point3<f64>) -> f64 {
        self.n.dot(&p.coords) - self.d
    }
}

/// Bounding sphere of a mesh in its own (unscaled) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sphere {
    center: Point3<f64>,
    radius: f64,
}

/// The sphere around the centre of the mesh's bounding box through its farthest vertex.
fn bounding_sphere(mesh: &TriMesh) -> Sphere {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in &mesh.positions {
        let v = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    if mesh.positions.is_empty() {
        return Sphere {
            center: Point3::origin(),
            radius: 0.0,
        };
    }
    let center = Point3::from((lo + hi) / 2.0);
    let radius = mesh
        .positions
        .iter()
        .map(|p| (Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) - center.coords).norm())
        .fold(0.0, f64::max);
    Sphere { center, radius }
}

/// The camera's field of view, and the bounding spheres of the meshes seen so far.
#[derive(Debug, Clone)]
pub struct Occlusion {
    planes: [Plane; 5],
    spheres: HashMap<usize, (Arc<TriMesh>, Sphere)>,
}

impl Occlusion {
    /// The field of view of a camera with intrinsics `intr` seen through `lens`, from the
    /// near distance `near` (metres) on.
    pub fn new(intr: &Intrinsics, lens: &Distortion, near: f64) -> Self {
        let (lo, hi) = border_bounds(intr, lens);
        let pad = (hi - lo) * FOV_MARGIN;
        let (lo, hi) = (lo - pad, hi + pad);
        let planes = [
            Plane::new(-Vector3::z(), -near.max(0.0)),
            Plane::new(Vector3::new(1.0, 0.0, -hi.x), 0.0),
            Plane::new(Vector3::new(-1.0, 0.0, lo.x), 0.0),
            Plane::new(Vector3::new(0.0, 1.0, -hi.y), 0.0),
            Plane::new(Vector3::new(0.0, -1.0, lo.y), 0.0),
        ];
        Self {
            planes,
            spheres: HashMap::new(),
        }
    }

    /// The visuals (some part of them) inside the field of view of the camera at `t_wc`,
    /// those on the camera's own body left out.
    pub fn in_view<'v>(
        &mut self,
        t_wc: &Isometry3<f64>,
        visuals: &'v [VisualInstance],
    ) -> Vec<&'v VisualInstance> {
        let t_cw = t_wc.inverse();
        let mut out = Vec::new();
        for v in visuals.iter().filter(|v| !v.camera_body) {
            let sphere = self.sphere(&v.mesh);
            let t_cm = t_cw * v.world_pose;
            let scale = Vector3::from(v.scale);
            let c = t_cm.transform_point(&Point3::from(sphere.center.coords.component_mul(&scale)));
            let r = sphere.radius * scale.abs().max();
            if self.planes.iter().any(|pl| pl.distance(&c) > r) {
                continue;
            }
            let outside_one_plane = self.planes.iter().any(|pl| {
                v.mesh.positions.iter().all(|p| {
                    let local = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    pl.distance(&t_cm.transform_point(&Point3::from(local.component_mul(&scale))))
                        > 0.0
                })
            });
            if !outside_one_plane {
                out.push(v);
            }
        }
        out
    }

    /// The dots of `target` that the `occluders` hide, at least in part, from the camera at
    /// `t_wc`, in id order; each with the first link found in the way. Tested: each dot's
    /// centre and [`RIM_SAMPLES`] points of its rim.
    pub fn hidden_dots(
        &mut self,
        t_wc: &Isometry3<f64>,
        target: &Target,
        occluders: &[&VisualInstance],
    ) -> Vec<HiddenDot> {
        self.hidden_dots_sampled(t_wc, target, occluders, &[(1.0, RIM_SAMPLES)])
    }

    /// [`Occlusion::hidden_dots`] on a fine grid of each dot's disc and of the ring of
    /// background the detector needs around it: its centre, then [`FINE_RIM_SAMPLES`]
    /// points on each of the circles at ⅓, ⅔, 1, 1¼ and 1½ of its radius. It finds a thin
    /// link that covers a sliver of a dot between the rim samples, or that touches the dot
    /// in the image so the detector can no longer separate them, as when the detector
    /// fails on a dot the coarse test sees as clear.
    pub fn hidden_dots_fine(
        &mut self,
        t_wc: &Isometry3<f64>,
        target: &Target,
        occluders: &[&VisualInstance],
    ) -> Vec<HiddenDot> {
        let rings = [1.0 / 3.0, 2.0 / 3.0, 1.0, 1.25, 1.5].map(|f| (f, FINE_RIM_SAMPLES));
        self.hidden_dots_sampled(t_wc, target, occluders, &rings)
    }

    /// The dots hidden at their centre or at any point of `rings` (fraction of the radius,
    /// points on that circle).
    fn hidden_dots_sampled(
        &mut self,
        t_wc: &Isometry3<f64>,
        target: &Target,
        occluders: &[&VisualInstance],
        rings: &[(f64, usize)],
    ) -> Vec<HiddenDot> {
        if occluders.is_empty() {
            return Vec::new();
        }
        let eye = Point3::from(t_wc.translation.vector);
        let mut out = Vec::new();
        for dot in target.dots() {
            let on_plane = |q: crate::na::Point2<f64>| {
                target.pose.transform_point(&Point3::new(q.x, q.y, 0.0))
            };
            if let Some(link) = self.blocking(&eye, &on_plane(dot.center_target), occluders) {
                out.push(HiddenDot {
                    id: dot.id,
                    link,
                    centre: true,
                });
                continue;
            }
            let rim = rings.iter().find_map(|&(fraction, samples)| {
                (0..samples).find_map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / samples as f64;
                    let offset = fraction * dot.radius * crate::na::Vector2::new(a.cos(), a.sin());
                    self.blocking(&eye, &on_plane(dot.center_target + offset), occluders)
                })
            });
            if let Some(link) = rim {
                out.push(HiddenDot {
                    id: dot.id,
                    link,
                    centre: false,
                });
            }
        }
        out
    }

    /// The ids of `points` (world) whose line of sight from the camera at `t_wc` the
    /// `occluders` block, each with the link in the way.
    pub fn hidden_points(
        &mut self,
        t_wc: &Isometry3<f64>,
        points: &[Point3<f64>],
        occluders: &[&VisualInstance],
    ) -> Vec<HiddenDot> {
        if occluders.is_empty() {
            return Vec::new();
        }
        let eye = Point3::from(t_wc.translation.vector);
        points
            .iter()
            .enumerate()
            .filter_map(|(id, p)| {
                self.blocking(&eye, p, occluders).map(|link| HiddenDot {
                    id,
                    link,
                    centre: true,
                })
            })
            .collect()
    }

    /// The link of the first occluder that the open segment from `a` to `b` (world) crosses.
    fn blocking(
        &mut self,
        a: &Point3<f64>,
        b: &Point3<f64>,
        occluders: &[&VisualInstance],
    ) -> Option<String> {
        for v in occluders {
            let sphere = self.sphere(&v.mesh);
            let scale = Vector3::from(v.scale);
            if scale.iter().any(|s| *s == 0.0) {
                continue;
            }
            // The segment in the mesh's own unscaled frame: an affine map keeps the segment
            // parameter, so a crossing at t there is one at t in the world.
            let to_mesh = |p: &Point3<f64>| {
                Point3::from(
                    v.world_pose
                        .inverse_transform_point(p)
                        .coords
                        .component_div(&scale),
                )
            };
            let (a_m, b_m) = (to_mesh(a), to_mesh(b));
            if segment_point_distance(&a_m, &b_m, &sphere.center) > sphere.radius {
                continue;
            }
            if segment_crosses_mesh(&a_m, &b_m, &v.mesh) {
                return Some(v.link.clone());
            }
        }
        None
    }

    fn sphere(&mut self, mesh: &Arc<TriMesh>) -> Sphere {
        // Keyed by the mesh's address; the kept Arc makes sure the address is not reused.
        let key = Arc::as_ptr(mesh) as usize;
        self.spheres
            .entry(key)
            .or_insert_with(|| (mesh.clone(), bounding_sphere(mesh)))
            .1
    }
}

/// The bounds of x/z and y/z over the rays of the image border (corners and edge points),
/// through `lens` when it is not zero.
fn border_bounds(intr: &Intrinsics, lens: &Distortion) -> (Point2<f64>, Point2<f64>) {
    let (w, h) = (intr.width as f64 - 0.5, intr.height as f64 - 0.5);
    let steps = 8;
    let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for k in 0..=steps {
        let s = k as f64 / steps as f64;
        let (x, y) = (-0.5 + s * (w + 0.5), -0.5 + s * (h + 0.5));
        for p in [
            Point2::new(x, -0.5),
            Point2::new(x, h),
            Point2::new(-0.5, y),
            Point2::new(w, y),
        ] {
            let md = intr.normalized_of_pixel(&p);
            let m = lens.undistort(md.x, md.y).unwrap_or((md.x, md.y));
            lo = Point2::new(lo.x.min(m.0), lo.y.min(m.1));
            hi = Point2::new(hi.x.max(m.0), hi.y.max(m.1));
        }
    }
    (lo, hi)
}

/// Distance from `c` to the segment from `a` to `b`.
fn segment_point_distance(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((c - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - c).norm()
}

/// Whether the open segment from `a` to `b` crosses a triangle of `mesh`.
fn segment_crosses_mesh(a: &Point3<f64>, b: &Point3<f64>, mesh: &TriMesh) -> bool {
    let vertex = |i: u32| {
        mesh.positions
            .get(i as usize)
            .map(|p| Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
    };
    mesh.indices.chunks_exact(3).any(
        |tri| match (vertex(tri[0]), vertex(tri[1]), vertex(tri[2])) {
            (Some(p0), Some(p1), Some(p2)) => segment_crosses_triangle(a, b, [&p0, &p1, &p2]),
            _ => false,
        },
    )
}

/// Möller–Trumbore: the segment a + t (b − a) meets the triangle at barycentric (u, v) with
/// u, v ≥ 0, u + v ≤ 1 and t strictly between 0 and 1 (a point on the target itself, at
/// t = 1, is not hidden by it).
fn segment_crosses_triangle(a: &Point3<f64>, b: &Point3<f64>, tri: [&Point3<f64>; 3]) -> bool {
    const T_EPS: f64 = 1e-9;
    let dir = b - a;
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = dir.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-18 {
        return false;
    }
    let inv = 1.0 / det;
    let s = a - tri[0];
    let u = s.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = dir.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = e2.dot(&q) * inv;
    t > T_EPS && t < 1.0 - T_EPS
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::PatternKind;

    /// An axis-aligned box of half sides `h`, centred on the origin of its frame.
    fn cube(h: [f32; 3]) -> Arc<TriMesh> {
        Arc::new(crate::robot::primitives::box_mesh(
            h.map(|v| 2.0 * v as f64),
        ))
    }

    fn visual(link: &str, mesh: Arc<TriMesh>, at: [f64; 3], scale: [f64; 3]) -> VisualInstance {
        VisualInstance {
            link: link.into(),
            mesh,
            world_pose: Isometry3::translation(at[0], at[1], at[2]),
            scale,
            color: [0.5, 0.5, 0.5, 1.0],
            camera_body: false,
        }
    }

    fn camera() -> (Intrinsics, Isometry3<f64>) {
        // World = camera frame: looking along +z.
        (Intrinsics::centered(800.0, 640, 480), Isometry3::identity())
    }

    #[test]
    fn triangle_crossings_against_hand_cases() {
        let (p0, p1, p2) = (
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(0.0, 1.0, 1.0),
        );
        let tri = [&p0, &p1, &p2];
        let a = Point3::new(0.2, 0.2, 0.0);
        assert!(segment_crosses_triangle(
            &a,
            &Point3::new(0.2, 0.2, 2.0),
            tri
        ));
        // Ends before the triangle, or exactly on it (the target point itself).
        assert!(!segment_crosses_triangle(
            &a,
            &Point3::new(0.2, 0.2, 0.9),
            tri
        ));
        assert!(!segment_crosses_triangle(
            &a,
            &Point3::new(0.2, 0.2, 1.0),
            tri
        ));
        // Passes beside it, or runs parallel to it.
        assert!(!segment_crosses_triangle(
            &a,
            &Point3::new(0.9, 0.9, 2.0),
            tri
        ));
        assert!(!segment_crosses_triangle(
            &Point3::new(0.2, 0.2, 1.0),
            &Point3::new(0.3, 0.3, 1.0),
            tri
        ));
    }

    #[test]
    fn field_of_view_keeps_what_the_pinhole_sees() {
        let (a, t_wc) = camera();
        let mut occ = Occlusion::new(&a, &Distortion::default(), 0.01);
        let unit = cube([0.01, 0.01, 0.01]);
        // Half-width of the view at z = 1: 320 / 800 = 0.4.
        let visuals = vec![
            visual("ahead", unit.clone(), [0.0, 0.0, 1.0], [1.0; 3]),
            visual("behind", unit.clone(), [0.0, 0.0, -1.0], [1.0; 3]),
            visual("left", unit.clone(), [-0.5, 0.0, 1.0], [1.0; 3]),
            visual("edge", unit.clone(), [0.405, 0.0, 1.0], [1.0; 3]),
            // Mostly behind, but its front face (z = 0.1) crosses the view: every vertex
            // is outside some plane, none outside all of them.
            visual(
                "reaching-forward",
                unit.clone(),
                [0.0, 0.0, -0.3],
                [40.0; 3],
            ),
            // Encloses the camera: seen from inside.
            visual("around", unit.clone(), [0.0, 0.0, 0.0], [5.0; 3]),
            // Right behind the lens, touching z = 0: behind the near plane.
            visual("flange", unit.clone(), [0.0, 0.0, -0.011], [1.0; 3]),
            // The camera's own housing around the lens: looked out of.
            VisualInstance {
                camera_body: true,
                ..visual("housing", unit, [0.0, 0.0, 0.0], [3.0; 3])
            },
        ];
        let seen: Vec<&str> = occ
            .in_view(&t_wc, &visuals)
            .iter()
            .map(|v| v.link.as_str())
            .collect();
        assert_eq!(seen, ["ahead", "edge", "reaching-forward", "around"]);
    }

    #[test]
    fn barrel_lens_widens_the_field_of_view() {
        let (a, _) = camera();
        let (lo0, hi0) = border_bounds(&a, &Distortion::default());
        let barrel = Distortion {
            k1: -0.25,
            ..Distortion::default()
        };
        let (lo, hi) = border_bounds(&a, &barrel);
        assert!((hi0.x - 0.4).abs() < 1e-3 && (lo0.y + 0.3).abs() < 1e-3);
        assert!(hi.x > hi0.x + 0.01 && lo.x < lo0.x - 0.01 && hi.y > hi0.y);
    }

    #[test]
    fn a_box_in_the_line_of_sight_hides_exactly_its_dot() {
        let (_, t_wc) = camera();
        // Target 1 m ahead facing the camera (its +z towards -z of the world).
        let pose = Isometry3::from_parts(
            crate::na::Translation3::new(0.0, 0.0, 1.0),
            crate::na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        let target = Target::new(pose, PatternKind::FourDots);
        let centres = target.dot_centers_world();
        let mut occ = Occlusion::new(
            &Intrinsics::centered(800.0, 640, 480),
            &Distortion::default(),
            0.01,
        );
        // A small box halfway along the line of sight to dot 2.
        let mid = centres[2].coords / 2.0;
        let blocker = visual("blocker", cube([0.005; 3]), [mid.x, mid.y, mid.z], [1.0; 3]);
        let hidden = occ.hidden_dots(&t_wc, &target, &[&blocker]);
        assert_eq!(
            hidden,
            [HiddenDot {
                id: 2,
                link: "blocker".into(),
                centre: true
            }]
        );
        assert_eq!(occ.hidden_points(&t_wc, &centres, &[&blocker]).len(), 1);
        // Shifted sideways by the dot's radius (halfway there): only its rim is hidden.
        // The rim sample at angle 0 lies along the target's x axis; halfway to the camera
        // its line of sight is half a radius from the centre's.
        let r = target.dots()[2].radius;
        let edge = mid + target.pose.rotation * Vector3::x() * (0.5 * r);
        let h = (0.2 * r) as f32;
        let grazing = visual("grazing", cube([h; 3]), [edge.x, edge.y, edge.z], [1.0; 3]);
        let hidden = occ.hidden_dots(&t_wc, &target, &[&grazing]);
        assert_eq!(hidden.len(), 1);
        assert!(!hidden[0].centre && hidden[0].id == 2);
        // A sliver between two rim samples (a thin box at 22.5° over the line of sight to the
        // rim, halfway to the camera): the coarse test misses it, the fine one finds it.
        let dir = target.pose.rotation
            * Vector3::new(22.5f64.to_radians().cos(), 22.5f64.to_radians().sin(), 0.0);
        let sliver_at = mid + dir * (0.5 * r);
        let thin = (0.04 * r) as f32;
        let sliver = visual(
            "sliver",
            cube([thin; 3]),
            [sliver_at.x, sliver_at.y, sliver_at.z],
            [1.0; 3],
        );
        assert!(occ.hidden_dots(&t_wc, &target, &[&sliver]).is_empty());
        let fine = occ.hidden_dots_fine(&t_wc, &target, &[&sliver]);
        assert_eq!(fine.len(), 1);
        assert!(!fine[0].centre && fine[0].id == 2 && fine[0].link == "sliver");
        // Behind the target: hides nothing.
        let behind = visual("behind", cube([0.05; 3]), [0.0, 0.0, 1.2], [1.0; 3]);
        assert!(occ.hidden_dots(&t_wc, &target, &[&behind]).is_empty());
    }
}
