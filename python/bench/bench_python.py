"""Wall time of the same scenario three ways, measured in turn (the machine drifts):

- ``cli``:  the CLI, ``homography-servo run SCENARIO`` (release build), a process per run;
- ``run``:  ``homography_servo.run(SCENARIO)`` from Python;
- ``step``: a ``Sim.step`` loop from Python with a numpy law each frame (the law's own
  twist read from ``obs.servo`` and passed back as ``twist=``, so the run is the same),
  Sim construction included.

    python python/bench/bench_python.py [--repeats 5] [--projected] [--cli PATH]

Prints the median of each and the ratios step/run and run/cli.
"""

import argparse
import os
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import homography_servo as hs

ROOT = Path(__file__).resolve().parents[2]


def time_cli(cli, scenario, projected):
    args = [str(cli), "run", str(scenario)] + (["--projected"] if projected else [])
    env = dict(os.environ, RUST_LOG="error")
    t0 = time.perf_counter()
    subprocess.run(args, env=env, stdout=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def time_run(scenario, projected):
    t0 = time.perf_counter()
    hs.run(scenario, projected=projected)
    return time.perf_counter() - t0


def time_step(scenario, projected):
    t0 = time.perf_counter()
    sim = hs.Sim(scenario, projected=projected)
    obs = sim.observation
    while not sim.done:
        twist = np.zeros(6) if obs.servo is None else np.asarray(obs.servo.twist) * 1.0
        obs = sim.step(twist=twist)
    return time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "regulation.toml"))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--projected", action="store_true")
    p.add_argument("--cli", default=str(ROOT / "target" / "release" / "homography-servo"))
    a = p.parse_args()
    times = {"cli": [], "run": [], "step": []}
    time_run(a.scenario, a.projected)  # warm-up: shaders, caches
    for _ in range(a.repeats):
        times["cli"].append(time_cli(a.cli, a.scenario, a.projected))
        times["run"].append(time_run(a.scenario, a.projected))
        times["step"].append(time_step(a.scenario, a.projected))
    med = {k: statistics.median(v) for k, v in times.items()}
    mode = "projected" if a.projected else "rendered"
    for k, v in times.items():
        print(f"{k:5s} {mode}: median {med[k]:.3f} s  ({', '.join(f'{x:.3f}' for x in v)})")
    print(f"step / run = {med['step'] / med['run']:.3f}   run / cli = {med['run'] / med['cli']:.3f}")


if __name__ == "__main__":
    main()
