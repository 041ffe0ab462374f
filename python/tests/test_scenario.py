"""Scenarios: parsing, overrides and their errors, as the CLI's."""

import numpy as np
import pytest

import homography_servo as hs
from conftest import DEFAULT


def test_from_file_and_set():
    s = hs.Scenario.from_file(DEFAULT)
    s.set("camera.pixel_noise_px", 0.5)
    s.set("estimator.gamma2", 0)
    s.set("sim.mode", "arm")
    assert "pixel_noise_px = 0.5" in s.to_toml()
    s.validate()


def test_a_bad_key_raises_scenario_error_naming_it():
    s = hs.Scenario.from_file(DEFAULT)
    with pytest.raises(hs.ScenarioError, match="camera.bogus"):
        s.set("camera.bogus", 1)
    with pytest.raises(hs.ScenarioError, match="camera.bogus"):
        hs.run(DEFAULT, set={"camera.bogus": 1})


def test_integers_set_as_integers_and_too_large_ones_name_the_key():
    s = hs.Scenario.from_file(DEFAULT)
    s.set("camera.width", np.int64(640))
    s.set("camera.height", np.uint16(480))
    assert "width = 640" in s.to_toml() and "height = 480" in s.to_toml()
    s.validate()
    with pytest.raises(hs.ScenarioError, match=r"camera.width.*out of range"):
        s.set("camera.width", 2**70)


def test_a_wrong_type_raises_scenario_error():
    s = hs.Scenario.from_file(DEFAULT)
    with pytest.raises(hs.ScenarioError, match="pixel_noise_px"):
        s.set("camera.pixel_noise_px", "loud")


def test_from_toml_errors_name_the_key():
    text = DEFAULT.read_text() + "\n[nonsense]\nx = 1\n"
    with pytest.raises(hs.ScenarioError, match="nonsense"):
        hs.Scenario.from_toml(text, DEFAULT.parent)


def test_from_toml_runs_like_the_file():
    s = hs.Scenario.from_toml(DEFAULT.read_text(), DEFAULT.parent)
    a = hs.run(s, set={"sim.duration_s": 1.0}, projected=True)
    b = hs.run(DEFAULT, set={"sim.duration_s": 1.0}, projected=True)
    assert list(a.telemetry) == list(b.telemetry)
    for k in a.telemetry:
        np.testing.assert_array_equal(a.telemetry[k], b.telemetry[k], err_msg=k)


def test_validation_errors_are_scenario_errors():
    with pytest.raises(hs.ScenarioError, match="duration_s"):
        hs.check(DEFAULT, set={"sim.duration_s": -1.0})


def test_a_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(hs.ScenarioError, match="missing.toml"):
        hs.Scenario.from_file(tmp_path / "missing.toml")
