"""Scenarios: loading, overrides and their errors (the CLI's messages)."""

import pytest

import homography_servo as hs
from conftest import DEFAULT


def test_from_file_from_toml_set_and_get():
    s = hs.Scenario.from_file(DEFAULT)
    assert s.get("desired.standoff_m") == 0.5
    s.set("camera.pixel_noise_px", 0.5).set("sim.seed", 7)
    assert s.get("camera.pixel_noise_px") == 0.5 and s.get("sim.seed") == 7
    again = hs.Scenario.from_toml(s.to_toml(), "copy")
    assert again.get("camera.pixel_noise_px") == 0.5 and again.origin == "copy"


def test_a_bad_key_raises_scenario_error_naming_it():
    s = hs.Scenario.from_file(DEFAULT)
    with pytest.raises(hs.ScenarioError, match="camera.no_such_key"):
        s.set("camera.no_such_key", 1)
    with pytest.raises(hs.ScenarioError, match="no_such_key"):
        hs.run(DEFAULT, projected=True, set={"camera.no_such_key": 1})
    with pytest.raises(hs.ScenarioError, match="camera.rate_hz"):
        s.set("camera.rate_hz", "fast")
    with pytest.raises(hs.ScenarioError, match="nonsense"):
        hs.Scenario.from_toml("nonsense = 1\n", "bad.toml")
    # A failed override leaves the scenario as it was.
    assert s.get("camera.rate_hz") == 30.0


def test_invalid_values_fail_validation_with_the_library_message():
    s = hs.Scenario.from_file(DEFAULT).set("camera.rate_hz", -5.0)
    with pytest.raises(hs.ScenarioError, match="rate_hz"):
        s.validate()
    with pytest.raises(hs.ScenarioError, match="rate_hz"):
        hs.Sim(s, projected=True)
