"""Homography-based visual servoing of a robot arm in simulation.

Whole runs (:func:`run`, as ``homography-servo run``), scenarios (:class:`Scenario`),
the step-wise loop (:class:`Sim`: one camera frame per :meth:`Sim.step`, driven by the
scenario's law or by your own twist or joint velocities), the image-fed servo
(:class:`Servo`: camera images in, the law's :class:`Command` out, as a real robot's loop
calls it), and thin wrappers of
:func:`check`, :func:`sweep` and :func:`compare`. Everything runs in the Rust library the
command line uses; errors are :class:`ScenarioError` and :class:`RunError` with the
library's messages.
"""

from ._native import (
    Command,
    FrameRefused,
    LawCommand,
    Observation,
    Run,
    RunError,
    Scenario,
    ScenarioError,
    Servo,
    ServoError,
    Sim,
    check,
    compare,
    run,
    sweep,
)

__all__ = [
    "Command",
    "FrameRefused",
    "LawCommand",
    "Observation",
    "Run",
    "RunError",
    "Scenario",
    "ScenarioError",
    "Servo",
    "ServoError",
    "Sim",
    "check",
    "compare",
    "run",
    "sweep",
]
