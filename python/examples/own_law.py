"""Your own law on the arm: image-based visual servoing (IBVS) in numpy, driving
``Sim.step(twist=...)`` until the features reach their desired pixels.

    python python/examples/own_law.py [SCENARIO] [--projected]

The law: v = -λ L⁺ (s - s*), with the point-feature interaction matrix L at the desired
depth (no depth estimate of its own, unlike the paper's law the scenario runs).
"""

import sys
from pathlib import Path

import numpy as np

import homography_servo as hs

ROOT = Path(__file__).resolve().parents[2]


def ibvs_twist(features, desired, fx, fy, u0, v0, depth, gain=0.8):
    """Camera twist [v; ω] (optical frame) from N×2 pixels; NaN features are skipped."""
    ok = ~np.isnan(features).any(axis=1)
    x = (features[ok, 0] - u0) / fx
    y = (features[ok, 1] - v0) / fy
    error = np.column_stack([x - (desired[ok, 0] - u0) / fx, y - (desired[ok, 1] - v0) / fy])
    z = np.full_like(x, depth)
    zeros = np.zeros_like(x)
    rows_u = np.column_stack([-1 / z, zeros, x / z, x * y, -(1 + x * x), y])
    rows_v = np.column_stack([zeros, -1 / z, y / z, 1 + y * y, -x * y, -x])
    interaction = np.vstack([rows_u, rows_v])
    return -gain * np.linalg.pinv(interaction) @ np.concatenate([error[:, 0], error[:, 1]])


def main(scenario=ROOT / "scenarios" / "regulation.toml", projected=False, depth=0.5):
    """Run IBVS on the scenario's arm; returns the Sim (ended) for inspection."""
    cam = hs.Scenario.from_file(scenario)
    sim = hs.Sim(cam, projected=projected)
    intr = sim.intrinsics
    obs = sim.reset()
    while not sim.done:
        twist = ibvs_twist(obs.features, obs.desired_features, *intr, depth=depth)
        obs = sim.step(twist=twist)
    summary = sim.summary()
    print(
        f"{sim.stop_reason}: final image error {summary['final_image_error_px']:.3f} px, "
        f"translation {summary['final_translation_error_mm']:.3f} mm, "
        f"rotation {summary['final_rotation_error_deg']:.4f} deg"
    )
    return sim


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(args[0] if args else ROOT / "scenarios" / "regulation.toml", "--projected" in sys.argv)
