"""The image-fed Servo: the black-box loop (Sim as camera and robot) converges as `run`
does, and bad images are refused with the package's exceptions."""

import runpy

import numpy as np
import pytest

import homography_servo as hs
from conftest import ROOT

REGULATION = ROOT / "scenarios" / "regulation.toml"


def test_the_black_box_loop_converges_as_the_built_in_loop():
    example = runpy.run_path(str(ROOT / "python" / "examples" / "black_box.py"))
    sim, servo = example["servo_loop"](str(REGULATION), set={"sim.duration_s": 6.0})
    boxed = sim.summary()["final_translation_error_mm"]
    built_in = hs.run(str(REGULATION), set={"sim.duration_s": 6.0}).summary["final_translation_error_mm"]
    print(f"black box {boxed:.4f} mm, built-in loop {built_in:.4f} mm")
    # From 150 mm off: both within a millimetre after 6 s, and within 5 % of each other.
    assert boxed < 1.0 and built_in < 1.0
    assert abs(boxed - built_in) < 0.05 * built_in
    assert abs(servo.depth_estimate - 0.566) < 0.01


def test_bad_images_are_refused_naming_the_shape():
    servo = hs.Servo(str(REGULATION))
    assert servo.image_size == (640, 480)
    with pytest.raises(hs.ServoError, match="uint8"):
        servo.update(np.zeros((480, 640), dtype=np.float32), 0.0)
    with pytest.raises(hs.ServoError, match="4×3 px"):
        servo.update(np.zeros((3, 4), dtype=np.uint8), 0.0)
    with pytest.raises(hs.ServoError, match="channels"):
        servo.update(np.zeros((480, 640, 2), dtype=np.uint8), 0.0)
    with pytest.raises(hs.FrameRefused, match="dots"):
        servo.update(np.full((480, 640, 3), 255, dtype=np.uint8), 0.0)
    with pytest.raises(hs.ServoError, match="realised_twist"):
        servo.update(np.full((480, 640), 255, dtype=np.uint8), 1.0, [0.0] * 5)
