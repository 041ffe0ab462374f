"""A servo built without a scenario, as on a real robot: the camera's intrinsics, the
reference image F* with the picture's corners in it, and the desired image taught by
showing (the camera recorded while the arm was moved from F* to the desired pose).

The simulator stands in for the camera and the arm: a first Sim, driven by its own law,
records the teaching images; a second, fresh Sim is then driven by the Servo.

    python without_scenario.py [SCENARIO]

prints the final pose error and the depth estimate.
"""

import sys
from pathlib import Path

import numpy as np

import homography_servo as hs

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "scenarios" / "picture.toml"


def picture_corners(camera_pose, centre, rpy, width_m):
    """The corners of a square picture `width_m` wide centred at `centre` (its frame at
    roll-pitch-yaw `rpy`, face along its +z) in the image of a camera at `camera_pose`
    (4×4, the optical frame in the world): what a user would click in F*."""
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    rot = rz @ ry @ rx
    h = width_m / 2
    world = [np.asarray(centre) + rot @ np.array(c) for c in
             ([-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0])]
    t_cw = np.linalg.inv(camera_pose)
    return [(t_cw[:3, :3] @ w + t_cw[:3, 3]) for w in world]


def teach(scenario, set=None, every=3):
    """Record F* and the images of the way to the desired pose (the Sim's own law moving
    the arm): every `every`-th frame, the last one the desired image."""
    sim = hs.Sim(scenario, set=set)
    obs = sim.reset()
    reference, pose = obs.image, obs.camera_pose
    images = []
    while not sim.done:
        obs = sim.step()
        if obs.index % every == 0 or sim.done:
            images.append(obs.image)
    return sim, reference, pose, images


def build_servo(sim, reference, reference_pose, images, target):
    """The Servo from plain values: no scenario."""
    fx, fy, u0, v0 = sim.intrinsics
    height, width = reference.shape[:2]
    corners = picture_corners(reference_pose, *target)
    region = [[fx * x / z + u0, fy * y / z + v0] for x, y, z in corners]
    return hs.Servo(
        intrinsics=dict(fx=fx, fy=fy, u0=u0, v0=v0, width=width, height=height),
        reference=reference,
        region=region,
        desired=images[-1],
        shown=images[:-1],
        front_end="points",
        estimator=dict(gamma2=5.0, z_hat0=0.3),
        rate_hz=1.0 / sim.frame_dt,
    )


def servo_loop(scenario, target, set=None):
    """Teach, build the Servo, then run a fresh Sim under it until it ends."""
    taught, reference, pose, images = teach(scenario, set=set)
    servo = build_servo(taught, reference, pose, images, target)
    sim = hs.Sim(scenario, set=set)
    obs = sim.reset()
    while not sim.done:
        try:
            twist = servo.update(obs.image, obs.t, obs.realised_twist).twist
        except hs.FrameRefused:
            twist = [0.0] * 6  # no measurement: hold still until the next image
        obs = sim.step(twist=twist)
    return sim, servo


# picture.toml's target: centre, roll-pitch-yaw, width.
PICTURE = ([0.9, 0.0, 0.4], [np.pi / 2, 0.0, -np.pi / 2], 0.3)


def main():
    scenario = sys.argv[1] if len(sys.argv) > 1 else str(DEFAULT)
    sim, servo = servo_loop(scenario, PICTURE)
    summary = sim.summary()
    print(
        f"final error {summary['final_translation_error_mm']:.4f} mm, "
        f"{summary['final_rotation_error_deg']:.4f} deg; "
        f"depth estimate {servo.depth_estimate:.4f} m ({sim.stop_reason})"
    )


if __name__ == "__main__":
    main()
