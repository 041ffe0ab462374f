"""The simulator as a black box: a camera and a robot, driven by the image-fed Servo.

Images come out of ``Sim.step`` (the rendered camera frame), go into ``Servo.update``
with the twist the arm realised, and the Servo's twist goes back into ``Sim.step``: the
loop a real robot runs, with the simulator standing in for the camera and the arm.

    python black_box.py [SCENARIO]

prints the final pose error and the depth estimate.
"""

import sys
from pathlib import Path

import homography_servo as hs

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "scenarios" / "regulation.toml"


def servo_loop(scenario, set=None):
    """Run the Sim under the Servo until the Sim ends; returns the Sim."""
    sim = hs.Sim(scenario, set=set)
    servo = hs.Servo(scenario, set=set)
    obs = sim.reset()
    while not sim.done:
        try:
            command = servo.update(obs.image, obs.t, obs.realised_twist)
            twist = command.twist
        except hs.FrameRefused:
            twist = [0.0] * 6  # no measurement: hold still until the next image
        obs = sim.step(twist=twist)
    return sim, servo


def main():
    scenario = sys.argv[1] if len(sys.argv) > 1 else str(DEFAULT)
    sim, servo = servo_loop(scenario)
    summary = sim.summary()
    print(
        f"final error {summary['final_translation_error_mm']:.4f} mm, "
        f"{summary['final_rotation_error_deg']:.4f} deg; "
        f"depth estimate {servo.depth_estimate:.4f} m ({sim.stop_reason})"
    )


if __name__ == "__main__":
    main()
