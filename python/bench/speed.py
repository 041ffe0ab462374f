"""The speed of the Python package against the CLI, on one scenario, rendered and projected.

    python python/bench/speed.py [SCENARIO] [--reps 5] [--cli PATH ...]

For each feature mode, `--reps` rounds, each timing in turn (interleaved, so a load that
comes and goes touches all alike): every CLI given (`run SCENARIO`, no output folder; the
process's whole wall time), `homography_servo.run(SCENARIO)`, and a `Sim` loop driven from
Python: `Sim(SCENARIO)`, `reset()`, then `step(twist=...)` with the law's twist read from
each observation as a numpy array (the caller's law costs what numpy costs). Prints the
medians and the ratios Sim loop / run and run / CLI.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import homography_servo as hs

ROOT = Path(__file__).resolve().parents[2]


def time_cli(cli, scenario, projected):
    args = [str(cli), "run", str(scenario)] + (["--projected"] if projected else [])
    t0 = time.perf_counter()
    subprocess.run(args, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def time_run(scenario, projected):
    t0 = time.perf_counter()
    hs.run(scenario, projected=projected)
    return time.perf_counter() - t0


def time_sim(scenario, projected):
    t0 = time.perf_counter()
    sim = hs.Sim(scenario, projected=projected)
    obs = sim.reset()
    zero = np.zeros(6)
    while not sim.done:
        twist = np.asarray(obs.servo.twist) if obs.servo is not None else zero
        obs = sim.step(twist=twist)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default=ROOT / "scenarios" / "regulation.toml")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--cli", action="append", default=[])
    a = ap.parse_args()
    clis = a.cli or [ROOT / "target" / "debug" / "homography-servo"]
    if not os.environ.get("XDG_RUNTIME_DIR"):
        os.environ["XDG_RUNTIME_DIR"] = tempfile.mkdtemp()
        os.chmod(os.environ["XDG_RUNTIME_DIR"], 0o700)
    for projected in (False, True):
        times = {f"cli {c}": [] for c in clis}
        times.update({"run": [], "sim loop": []})
        for _ in range(a.reps):
            for c in clis:
                times[f"cli {c}"].append(time_cli(c, a.scenario, projected))
            times["run"].append(time_run(a.scenario, projected))
            times["sim loop"].append(time_sim(a.scenario, projected))
        med = {k: statistics.median(v) for k, v in times.items()}
        mode = "projected" if projected else "rendered"
        print(f"{mode} ({a.reps} interleaved rounds, medians):")
        for k, v in med.items():
            print(f"  {k}: {v:.3f} s   (all: {', '.join(f'{x:.3f}' for x in times[k])})")
        print(f"  sim loop / run = {med['sim loop'] / med['run']:.2f}")
        for c in clis:
            print(f"  run / cli {c} = {med['run'] / med[f'cli {c}']:.2f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
