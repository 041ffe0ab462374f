"""Image-based visual servoing (IBVS) written in numpy, driving the simulated arm.

The law: v = -λ L⁺ (s - s*), with s the normalised image coordinates of the four dots and
L their interaction matrix, taken as the mean of the current and the desired one at the
desired depth Z* (the scenario's standoff). The simulator maps the camera twist to the
joints through the same limits and dynamics as its own (homography-based) law.

    python examples/own_law.py [scenario.toml]
"""

import sys
from pathlib import Path

import numpy as np

import homography_servo as hs

DEFAULT = Path(__file__).resolve().parents[2] / "scenarios" / "regulation.toml"


def interaction(xy, z):
    """Stacked 2×6 interaction matrices of points (x, y) at depth z (camera frame)."""
    rows = []
    for x, y in xy:
        rows.append([-1 / z, 0, x / z, x * y, -(1 + x * x), y])
        rows.append([0, -1 / z, y / z, 1 + y * y, -x * y, -x])
    return np.array(rows)


def ibvs(sim, z_star, gain=1.0):
    """Drive `sim` to the end of its run with IBVS at desired depth `z_star` (m)."""
    a_inv = np.linalg.inv(sim.intrinsics)
    normalise = lambda px: (np.c_[px, np.ones(len(px))] @ a_inv.T)[:, :2]
    obs = sim.observation
    s_star = normalise(obs.desired_features)
    l_star = interaction(s_star, z_star)
    while not sim.done:
        if np.isnan(obs.features).any():
            twist = np.zeros(6)  # no image this frame: hold still
        else:
            s = normalise(obs.features)
            l_mean = 0.5 * (interaction(s, z_star) + l_star)
            twist = -gain * np.linalg.pinv(l_mean) @ (s - s_star).ravel()
        obs = sim.step(twist=twist)
    return sim.summary()


def main(scenario=DEFAULT, projected=False):
    """Run IBVS on `scenario`; returns the summary (``summary["converged"]``)."""
    s = hs.Scenario.from_file(scenario)
    sim = hs.Sim(s, projected=projected)
    return ibvs(sim, z_star=s.get("desired.standoff_m"))


if __name__ == "__main__":
    summary = main(sys.argv[1] if len(sys.argv) > 1 else DEFAULT)
    print(
        f"IBVS: converged={summary['converged']}, final error "
        f"{summary['final_translation_error_mm']:.3f} mm, "
        f"{summary['final_rotation_error_deg']:.4f} deg"
    )
    sys.exit(0 if summary["converged"] else 3)
