"""The step-wise Sim: the same loop as run, the caller's commands, observations, errors."""

import math
import runpy

import numpy as np
import pytest

import homography_servo as hs
from conftest import DEFAULT, ROOT


def step_to_the_end(sim, **command):
    obs = sim.reset()
    while not sim.done:
        obs = sim.step(**command)
    return obs


@pytest.mark.parametrize("projected", [True, False])
def test_stepping_with_the_law_gives_the_telemetry_of_run(projected, default_run):
    run = default_run if not projected else hs.run(DEFAULT, projected=True)
    sim = hs.Sim(DEFAULT, projected=projected)
    step_to_the_end(sim)
    assert sim.stop_reason == run.stop_reason
    ours = sim.telemetry()
    assert list(ours) == list(run.telemetry)
    for name, column in run.telemetry.items():
        np.testing.assert_array_equal(ours[name], column, err_msg=name)
    assert sim.summary()["converged"] == run.summary["converged"]


def test_observation_shapes_and_the_image():
    sim = hs.Sim(DEFAULT)
    obs = sim.reset()
    n = obs.features.shape[0]
    assert obs.features.shape == (n, 2) and obs.desired_features.shape == (n, 2)
    assert obs.homography.shape == (3, 3)
    assert obs.camera_pose.shape == (4, 4)
    np.testing.assert_allclose(obs.camera_pose[3], [0, 0, 0, 1])
    assert obs.joints.shape == (len(sim.joint_names),)
    assert obs.servo.twist.shape == (6,) and obs.servo.e_v.shape == (3,)
    assert obs.servo.depth_estimate > 0
    image = obs.image
    width, height = 640, 480
    s = hs.Scenario.from_file(DEFAULT)
    for line in s.to_toml().splitlines():
        if line.startswith("width"):
            width = int(line.split("=")[1])
        if line.startswith("height"):
            height = int(line.split("=")[1])
    assert image.shape == (height, width, 3)
    assert image.dtype == np.uint8
    assert image.std() > 0, "the frame shows the target"
    assert obs.image is image


def test_a_projected_sim_has_no_image():
    obs = hs.Sim(DEFAULT, projected=True).reset()
    assert obs.image is None
    assert not np.isnan(obs.features).any()


def test_bad_commands_are_value_errors_and_change_nothing():
    sim = hs.Sim(DEFAULT, projected=True)
    sim.reset()
    with pytest.raises(ValueError, match="6 values"):
        sim.step(twist=[0.0] * 5)
    with pytest.raises(ValueError, match="joint_velocities has 2 values"):
        sim.step(joint_velocities=[0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        sim.step(twist=[0, 0, math.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="not both"):
        sim.step(twist=[0.0] * 6, joint_velocities=[0.0] * 6)
    with pytest.raises(ValueError, match="1-D"):
        sim.step(twist=np.zeros((2, 3)))
    with pytest.raises(ValueError):
        sim.step(twist="fast")
    assert len(sim.telemetry()["t"]) == 0, "a refused command steps nothing"


def test_a_twist_moves_the_camera_along_its_optical_axis():
    sim = hs.Sim(DEFAULT, projected=True)
    obs = sim.reset()
    start = obs.camera_pose.copy()
    for _ in range(15):
        obs = sim.step(twist=[0, 0, 0.02, 0, 0, 0])
    moved = obs.camera_pose[:3, 3] - start[:3, 3]
    axis = start[:3, 2]
    assert moved @ axis > 0.5 * 0.02 * 15 * sim.frame_dt * 0.5
    assert np.linalg.norm(moved - (moved @ axis) * axis) < 0.3 * np.linalg.norm(moved)
    tm = sim.telemetry()
    np.testing.assert_allclose(tm["vcmd_z"], 0.02)


def test_joint_velocities_go_through_the_limits():
    sim = hs.Sim(DEFAULT, projected=True)
    sim.reset()
    n = len(sim.joint_names)
    # The wrist's last joint turns the camera about (nearly) its optical axis: the dots
    # stay in view while the command asks for far more than the joint's velocity limit.
    command = [0.0] * (n - 1) + [100.0]
    for _ in range(3):
        sim.step(joint_velocities=command)
    tm = sim.telemetry()
    assert tm["velocity_saturated"].all()
    last = tm[f"qd_{sim.joint_names[-1]}"]
    assert 0 < last[-1] < 10.0, "the velocity limit held"
    assert abs(tm["wcmd_z"][-1]) > 0, "the commanded twist is the limited command's"


def test_summary_and_write_at_any_time(tmp_path):
    sim = hs.Sim(DEFAULT, projected=True)
    sim.reset()
    for _ in range(10):
        sim.step()
    assert not sim.done and sim.stop_reason is None
    assert sim.summary()["stop_reason"] == "interrupted"
    files = {p.name for p in sim.write(tmp_path)}
    assert {"telemetry.csv", "summary.json", "report.html"} <= files
    lines = (tmp_path / "telemetry.csv").read_text().splitlines()
    assert len(lines) == 11


def test_write_after_the_end_writes_the_clis_telemetry(tmp_path):
    run = hs.run(DEFAULT, projected=True, out=tmp_path / "run")
    sim = hs.Sim(DEFAULT, projected=True)
    step_to_the_end(sim)
    sim.write(tmp_path / "sim")
    ours = (tmp_path / "sim" / "telemetry.csv").read_bytes()
    assert ours == (tmp_path / "run" / "telemetry.csv").read_bytes()
    assert run.summary["stop_reason"] == sim.summary()["stop_reason"]


def test_stepping_after_the_end_is_a_run_error():
    sim = hs.Sim(DEFAULT, set={"sim.duration_s": 0.5}, projected=True)
    step_to_the_end(sim)
    with pytest.raises(hs.RunError, match="ended"):
        sim.step()
    assert len(sim.reset().features) > 0 and not sim.done


def test_free_flying_scenarios_do_not_step():
    with pytest.raises(hs.RunError, match="free-flying"):
        hs.Sim(DEFAULT, set={"sim.mode": "free-flying"}, projected=True)


def test_own_law_example_converges():
    example = runpy.run_path(str(ROOT / "python" / "examples" / "own_law.py"))
    sim = example["main"]()
    summary = sim.summary()
    assert summary["converged"], summary
    assert summary["final_translation_error_mm"] < 1.0


@pytest.mark.parametrize("scenario", ["regulation.toml", "eye-to-hand.toml"])
def test_the_laws_own_twist_given_back_gives_the_run(scenario):
    path = ROOT / "scenarios" / scenario
    run = hs.run(path, projected=True)
    sim = hs.Sim(path, projected=True)
    obs = sim.reset()
    while not sim.done:
        obs = sim.step(twist=obs.servo.twist if obs.servo is not None else None)
    ours = sim.telemetry()
    for name, column in run.telemetry.items():
        np.testing.assert_array_equal(ours[name], column, err_msg=name)


@pytest.mark.parametrize(
    "scenario, overrides",
    [
        ("tracking.toml", {}),
        ("eye-to-hand.toml", {}),
        # With latency the CLI's run renders on a second thread (overlapped); the Sim
        # steps the camera inline, with the same telemetry.
        ("regulation.toml", {"camera.latency_frames": 2, "sim.duration_s": 3.0}),
    ],
)
def test_stepping_with_the_law_matches_run_on_other_scenarios(scenario, overrides):
    path = ROOT / "scenarios" / scenario
    run = hs.run(path, set=overrides)
    sim = hs.Sim(path, set=overrides)
    step_to_the_end(sim)
    ours = sim.telemetry()
    for name, column in run.telemetry.items():
        np.testing.assert_array_equal(ours[name], column, err_msg=name)
