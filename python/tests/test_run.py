"""Whole runs: convergence, the telemetry against the CLI's telemetry.csv, the GIL, Ctrl-C."""

import csv
import json
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import homography_servo as hs
from conftest import DEFAULT, ROOT, cli_binary


def read_csv(path):
    """telemetry.csv as column → float64 array (empty cells NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {
        name: np.array([float(r[j]) if r[j] else np.nan for r in body])
        for j, name in enumerate(header)
    }


def assert_same_telemetry(ours, theirs):
    assert list(ours) == list(theirs), "columns differ"
    for name in theirs:
        assert ours[name].dtype == np.float64
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)


def test_default_scenario_converges(default_run):
    assert default_run.summary["converged"] is True
    assert default_run.converged
    assert default_run.stop_reason == default_run.summary["stop_reason"]
    assert default_run.summary["final_translation_error_mm"] < 1.0


@pytest.mark.parametrize("projected", [False, True])
def test_telemetry_equals_the_cli_csv(tmp_path, projected):
    args = [str(cli_binary()), "run", str(DEFAULT), "--out", str(tmp_path / "cli")]
    if projected:
        args.append("--projected")
    subprocess.run(args, check=True, capture_output=True)
    run = hs.run(DEFAULT, projected=projected, out=tmp_path / "py")
    cli = read_csv(tmp_path / "cli" / "telemetry.csv")
    assert_same_telemetry(run.telemetry, cli)
    assert_same_telemetry(read_csv(tmp_path / "py" / "telemetry.csv"), cli)
    summary = json.loads((tmp_path / "py" / "summary.json").read_text())
    assert summary["stop_reason"] == run.stop_reason
    assert {p.name for p in run.files} >= {"telemetry.csv", "summary.json", "report.html"}


def test_overrides_reach_the_run():
    run = hs.run(DEFAULT, set={"sim.duration_s": 1.0}, projected=True)
    assert run.telemetry["t"][-1] == pytest.approx(1.0)


def test_the_gil_is_released_while_running():
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    counter = threading.Thread(target=count)
    started = time.perf_counter()
    counter.start()
    hs.run(DEFAULT, set={"sim.duration_s": 4.0}, projected=True)
    ended = time.perf_counter()
    stop.set()
    counter.join()
    during = [t for t in ticks if started + 0.05 < t < ended - 0.05]
    # With the GIL held for the whole run the counter would not tick at all meanwhile.
    assert len(during) > 0.3 * (ended - started - 0.1) / 0.005


CHILD = """
import signal, sys, homography_servo as hs
# A shell that starts jobs in the background leaves SIGINT ignored in them, and Python then
# keeps it ignored: restore the handler that raises KeyboardInterrupt.
signal.signal(signal.SIGINT, signal.default_int_handler)
print("started", flush=True)
try:
    hs.run(sys.argv[1], set={"sim.duration_s": 3000.0}, projected=True, out=sys.argv[2])
    print("not interrupted")
except KeyboardInterrupt as e:
    print("interrupted", e.run.stop_reason, len(e.run.telemetry["t"]), flush=True)
"""


def test_ctrl_c_keeps_the_results_and_raises_keyboard_interrupt(tmp_path):
    out = tmp_path / "out"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(DEFAULT), str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert child.stdout.readline().strip() == "started"
    # Interrupt once the run is under way: its telemetry streams into the staging folder.
    streaming = out / ".homography-servo-staging" / ".telemetry.partial.csv"
    deadline = time.monotonic() + 60
    while not streaming.is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert streaming.is_file(), "the run never started streaming its telemetry"
    time.sleep(0.3)
    child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=60)
    words = stdout.split()
    assert words[:2] == ["interrupted", "interrupted"], stdout + stderr
    assert int(words[2]) > 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted"
    assert len(read_csv(out / "telemetry.csv")["t"]) == int(words[2])


def test_free_flying_and_picture_scenarios_run_whole():
    free = hs.run(DEFAULT, set={"sim.mode": "free-flying"}, projected=True)
    assert free.converged and not any(k.startswith("q_") for k in free.telemetry)
    picture = hs.run(ROOT / "scenarios" / "picture.toml", projected=True)
    assert list(picture.telemetry)[-6:] == [
        "points_tracked", "inliers", "area_px", "iterations", "photometric_rms", "outlier_fraction",
    ]


def test_sweep_runs_a_small_grid(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        f'scenario = "{DEFAULT}"\n'
        "[set]\n"
        '"sim.duration_s" = 1.0\n'
        "[grid]\n"
        '"camera.pixel_noise_px" = [0.0, 0.5]\n'
    )
    report = hs.sweep(spec, tmp_path / "out", jobs=1, projected=True)
    assert report["ran"] == 2 and report["failed"] == 0 and report["complete"]
    again = hs.sweep(spec, tmp_path / "out", jobs=1, projected=True)
    assert again["ran"] == 0 and again["skipped"] == 2
    with pytest.raises(hs.RunError, match="shard"):
        hs.sweep(spec, tmp_path / "other", shard="3/2")


def test_check_returns_the_notes():
    notes = hs.check(DEFAULT)
    assert any("target in view" in n for n in notes)


def test_compare_writes_one_row_per_law(tmp_path):
    rows = hs.compare(DEFAULT, ["paper", "ibvs"], tmp_path, set={"sim.duration_s": 2.0}, projected=True)
    assert [r["law"] for r in rows] == ["paper", "ibvs"]
    assert (tmp_path / "comparison.csv").exists()
