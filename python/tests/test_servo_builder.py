"""A Servo built from keyword arguments, without a scenario: the teach-by-showing example
converges on the Sim as camera and robot, and bad keywords are refused naming the key."""

import runpy

import numpy as np
import pytest

import homography_servo as hs
from conftest import ROOT

PICTURE = ROOT / "scenarios" / "picture.toml"
EXAMPLE = ROOT / "python" / "examples" / "without_scenario.py"


def test_a_servo_built_from_keywords_converges_on_the_sim():
    example = runpy.run_path(str(EXAMPLE))
    short = {"sim.duration_s": 6.0}
    sim, servo = example["servo_loop"](str(PICTURE), example["PICTURE"], set=short)
    boxed = sim.summary()["final_translation_error_mm"]
    built_in = hs.run(str(PICTURE), set=short).summary["final_translation_error_mm"]
    print(f"servo from keywords {boxed:.4f} mm, built-in loop {built_in:.4f} mm")
    assert servo.front_end == "points"
    # From 151 mm off, 6 s: both within a millimetre (the desired image is where the
    # built-in loop stopped, so the two cannot agree closer than its own error).
    assert boxed < 1.0 and built_in < 1.0


@pytest.fixture(scope="module")
def views():
    example = runpy.run_path(str(EXAMPLE))
    sim = hs.Sim(str(PICTURE), set={"sim.duration_s": 1.0})
    obs = sim.reset()
    fx, fy, u0, v0 = sim.intrinsics
    corners = example["picture_corners"](obs.camera_pose, *example["PICTURE"])
    region = [[fx * x / z + u0, fy * y / z + v0] for x, y, z in corners]
    intrinsics = dict(fx=fx, fy=fy, u0=u0, v0=v0, width=640, height=480)
    return dict(intrinsics=intrinsics, reference=obs.image, region=region, desired=obs.image,
                estimator=dict(z_hat0=0.3))


def test_a_servo_of_its_own_reference_commands_rest(views):
    servo = hs.Servo(**views)
    assert servo.image_size == (640, 480)
    command = servo.update(views["reference"], 0.0)
    assert np.abs(command.twist).max() < 1e-6
    grey = np.asarray(views["reference"][..., :3].mean(axis=2), dtype=np.uint8)
    tracking = hs.Servo(**{**views, "desired": [(0.0, grey), (0.1, grey), (0.2, grey)]})
    assert tracking.front_end == "points"


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(features={"min_pointz": 3}), "features: unknown field `min_pointz`"),
        (dict(control={"k_v": -1.0}), "k_v"),
        (dict(estimator={"z_hat0_ratio": 0.5}), "estimator.z_hat0"),
        (dict(estimator={"gamma1": "big"}), "estimator: invalid type"),
        (dict(intrinsics={"fx": 800.0}), "intrinsics: missing field"),
        (dict(region=[[0.0, 0.0]] * 3), "3 corners given"),
        (dict(region=[[0.0, 0.0, 1.0]] * 4), r"region\[0\]"),
        (dict(reference=np.zeros((10, 10), dtype=np.uint8)), "10×10 px"),
        (dict(desired=np.zeros((480, 640), dtype=np.float32)), "desired: .*uint8"),
        (dict(desired=[(0.0, np.zeros((480, 640), np.uint8)), "x"]), r"desired\[1\]"),
        (dict(shown=[np.zeros((4, 4), np.uint8)]), "shown image 0"),
        (dict(front_end="dots"), "features.front_end"),
        (dict(front_end="sift"), "front_end: unknown variant `sift`"),
        (dict(rate_hz=0.0), "camera.rate_hz = 0"),
        (dict(distortion=[0.1, 0.0]), "distortion"),
        (dict(target={"pattern": "four-dots"}), "not both"),
        (dict(camera__rate_hz=15), "camera__rate_hz: not a keyword"),
    ],
)
def test_bad_keywords_are_refused_naming_the_key(views, change, message):
    with pytest.raises(hs.ServoError, match=message):
        hs.Servo(**{**views, **change})


def test_a_scenario_and_builder_keywords_do_not_mix(views):
    with pytest.raises(hs.ServoError, match="reference: a servo of a scenario"):
        hs.Servo(str(PICTURE), reference=views["reference"])
    with pytest.raises(hs.ServoError, match="not both"):
        hs.Servo(str(PICTURE), intrinsics=views["intrinsics"])
    with pytest.raises(hs.ServoError, match="give a scenario"):
        hs.Servo()
