"""Whole runs: the CLI's results, the CLI's files, Ctrl-C, the thin wrappers."""

import _thread
import threading

import pytest

import homography_servo as hs
from conftest import DEFAULT, assert_columns_equal_csv, run_cli


def test_run_converges_and_its_telemetry_is_the_cli_csv(tmp_path):
    run = hs.run(str(DEFAULT), out=tmp_path / "py")
    assert run.converged and run.summary["converged"]
    assert run.stop_reason == "duration-elapsed"
    assert run.summary["final_translation_error_mm"] < 1.0
    # The CLI, same scenario and seed, in its own process.
    assert run_cli("run", DEFAULT, "--out", tmp_path / "cli") == 0
    cli_csv = tmp_path / "cli" / "telemetry.csv"
    assert_columns_equal_csv(run.telemetry, cli_csv)
    assert (tmp_path / "py" / "telemetry.csv").read_bytes() == cli_csv.read_bytes()
    assert {p.name for p in map(__import__("pathlib").Path, run.files)} >= {
        "telemetry.csv",
        "summary.json",
    }


def test_projected_run_matches_the_cli_too(tmp_path):
    run = hs.run(DEFAULT, projected=True, set={"camera.pixel_noise_px": 0.3})
    args = ["run", DEFAULT, "--projected", "--set", "camera.pixel_noise_px=0.3"]
    run_cli(*args, "--out", tmp_path)
    assert_columns_equal_csv(run.telemetry, tmp_path / "telemetry.csv")
    assert run.adapter is None


def test_ctrl_c_ends_the_run_keeps_results_and_raises_keyboard_interrupt(tmp_path):
    # A long run: 20 simulated minutes, far longer than the interrupt's delay.
    long = hs.Scenario.from_file(DEFAULT).set("sim.duration_s", 1200.0)
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    with pytest.raises(KeyboardInterrupt) as caught:
        hs.run(long, projected=True, out=tmp_path)
    timer.cancel()
    run = caught.value.run
    assert run.stop_reason == "interrupted"
    t = run.telemetry["t"]
    assert 0 < len(t) and t[-1] < 1200.0
    assert_columns_equal_csv(run.telemetry, tmp_path / "telemetry.csv")


def test_check_returns_the_cli_notes():
    notes = hs.check(DEFAULT)
    assert any(n.startswith("robot: 6 joints") for n in notes)
    assert any("in view" in n for n in notes)


def test_compare_and_sweep_wrap_the_library(tmp_path):
    rows = hs.compare(DEFAULT, ["paper", "ibvs"], tmp_path / "cmp", projected=True)
    assert [r["law"] for r in rows] == ["paper", "ibvs"]
    assert (tmp_path / "cmp" / "comparison.csv").exists()
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        f'scenario = "{DEFAULT}"\n[grid]\n"camera.pixel_noise_px" = [0.0, 0.2]\n'
    )
    report = hs.sweep(spec, tmp_path / "sweep", jobs=1, projected=True)
    assert report["ran"] == 2 and report["complete"]
